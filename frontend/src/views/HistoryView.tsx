import { useCallback, useState } from "react";
import type { ApiClient } from "../api/client";
import type { RunFilters, RunState } from "../api/types";
import { RunsTable } from "../components/RunsHistory";
import { SelectField } from "../components/SelectField";
import { usePolling } from "../lib/hooks";

interface Props {
  api: ApiClient;
}

const PAGE_SIZES = [25, 50, 100, 200] as const;
const STATES: RunState[] = ["queued", "armed", "running", "completed", "aborted", "cancelled"];
const POLL_MS = 10_000;
const SCENARIOS_POLL_MS = 60_000;
/** The newest campaigns offered in the campaign filter. */
const CAMPAIGNS_LISTED = 200;

/** Every run of every field, filtered by state, method, scenario and campaign, a page at a time. */
export function HistoryView({ api }: Props) {
  const [state, setState] = useState<RunState | "">("");
  const [method, setMethod] = useState("");
  const [scenario, setScenario] = useState("");
  const [campaign, setCampaign] = useState("");
  const [limit, setLimit] = useState<number>(50);
  const [offset, setOffset] = useState(0);

  const scenarios = usePolling(
    useCallback(() => api.scenarios(), [api]),
    SCENARIOS_POLL_MS,
  );
  const methods = [...new Set((scenarios.data ?? []).flatMap((s) => s.methods))];
  const campaigns = usePolling(
    useCallback(() => api.campaigns({ limit: CAMPAIGNS_LISTED }), [api]),
    POLL_MS,
  );

  const runs = usePolling(
    useCallback(() => {
      const filters: RunFilters = { limit, offset };
      if (state) filters.state = state;
      if (method) filters.method = method;
      if (scenario) filters.scenario_key = scenario;
      if (campaign) filters.campaign_id = Number(campaign);
      return api.runs(filters);
    }, [api, state, method, scenario, campaign, limit, offset]),
    POLL_MS,
  );

  const filter = (set: (v: string) => void) => (v: string) => {
    set(v);
    setOffset(0);
  };
  const page = runs.data ?? [];

  return (
    <main className="page">
      <section className="panel" aria-label="History">
        <h2>History</h2>
        <form className="filters" onSubmit={(e) => e.preventDefault()}>
          <SelectField
            label="State"
            testId="filter-state"
            value={state}
            options={STATES}
            onChange={filter((v) => setState(v as RunState | ""))}
            any="any"
          />
          <SelectField
            label="Method"
            testId="filter-method"
            value={method}
            options={methods}
            onChange={filter(setMethod)}
            any="any"
          />
          <SelectField
            label="Scenario"
            testId="filter-scenario"
            value={scenario}
            options={(scenarios.data ?? []).map((s) => ({ value: s.key, label: s.name }))}
            onChange={filter(setScenario)}
            any="any"
          />
          <SelectField
            label="Campaign"
            testId="filter-campaign"
            value={campaign}
            options={(campaigns.data ?? []).map((c) => ({
              value: String(c.id),
              label: `#${c.id} ${c.spec.method} ${c.spec.sampling} (${c.spec.runs} runs)`,
            }))}
            onChange={filter(setCampaign)}
            any="any"
          />
          <SelectField
            label="Per page"
            value={String(limit)}
            options={PAGE_SIZES.map(String)}
            onChange={filter((v) => setLimit(Number(v)))}
          />
        </form>
        {runs.error && <p className="error">Runs not updated: {runs.error}</p>}
        {!runs.data ? <p className="muted">Loading runs…</p> : <RunsTable runs={page} />}
        <div className="pager">
          <button
            type="button"
            disabled={offset === 0}
            onClick={() => setOffset(Math.max(0, offset - limit))}
          >
            ← newer
          </button>
          <span className="muted" data-testid="history-range">
            {page.length === 0 ? "none" : `runs ${offset + 1}–${offset + page.length}`}
          </span>
          <button
            type="button"
            data-testid="history-older"
            disabled={page.length < limit}
            onClick={() => setOffset(offset + limit)}
          >
            older →
          </button>
        </div>
      </section>
    </main>
  );
}
