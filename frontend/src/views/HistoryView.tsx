import { useCallback, useState } from "react";
import type { ApiClient } from "../api/client";
import type { RunFilters, RunState } from "../api/types";
import { Pager } from "../components/Pager";
import { RunsTable } from "../components/RunsHistory";
import { SelectField } from "../components/SelectField";
import { usePageOffset, usePolling } from "../lib/hooks";
import { allMethods, scenarioChoices, useScenarios } from "../lib/scenarios";

interface Props {
  api: ApiClient;
}

const PAGE_SIZES = [25, 50, 100, 200] as const;
const STATES: RunState[] = ["queued", "armed", "running", "completed", "aborted", "cancelled"];
const POLL_MS = 10_000;
/** The newest campaigns offered in the campaign filter. */
const CAMPAIGNS_LISTED = 200;

/** Every run of every field, filtered by state, method, scenario and campaign, a page at a time. */
export function HistoryView({ api }: Props) {
  const [state, setState] = useState<RunState | "">("");
  const [method, setMethod] = useState("");
  const [scenario, setScenario] = useState("");
  const [campaign, setCampaign] = useState("");
  const [limit, setLimit] = useState<number>(50);
  const { offset, setOffset, filter } = usePageOffset();

  const scenarios = useScenarios(api);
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
            options={allMethods(scenarios.data)}
            onChange={filter(setMethod)}
            any="any"
          />
          <SelectField
            label="Scenario"
            testId="filter-scenario"
            value={scenario}
            options={scenarioChoices(scenarios.data)}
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
        <Pager
          offset={offset}
          pageSize={limit}
          count={page.length}
          onOffset={setOffset}
          olderTestId="history-older"
        >
          <span className="muted" data-testid="history-range">
            {page.length === 0 ? "none" : `runs ${offset + 1}–${offset + page.length}`}
          </span>
        </Pager>
      </section>
    </main>
  );
}
