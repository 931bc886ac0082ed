import { useCallback, useState } from "react";
import type { ApiClient } from "../api/client";
import {
  type CampaignFilters,
  type CreateCampaignRequest,
  SAMPLINGS,
  type Sampling,
} from "../api/types";
import { CampaignForm } from "../components/CampaignForm";
import { CampaignList } from "../components/CampaignList";
import { Pager } from "../components/Pager";
import { SelectField } from "../components/SelectField";
import { usePageOffset, usePolling } from "../lib/hooks";
import { allMethods, scenarioChoices, useScenarios } from "../lib/scenarios";

interface Props {
  api: ApiClient;
  userRole: string;
}

const POLL_MS = 5000;
const PAGE = 50;

/**
 * Campaigns (issues 5 and 6): many concrete scenarios drawn from one logical scenario, queued
 * as runs, measured together. Schedule one here; each campaign's page has its Table II
 * summary, its runs and its report.
 */
export function CampaignsView({ api, userRole }: Props) {
  const scenarios = useScenarios(api);
  const [scenario, setScenario] = useState("");
  const [method, setMethod] = useState("");
  const [sampling, setSampling] = useState<Sampling | "">("");
  const { offset, setOffset, filter } = usePageOffset();

  const campaigns = usePolling(
    useCallback(() => {
      const filters: CampaignFilters = { limit: PAGE, offset };
      if (scenario) filters.scenario_key = scenario;
      if (method) filters.method = method;
      if (sampling) filters.sampling = sampling;
      return api.campaigns(filters);
    }, [api, scenario, method, sampling, offset]),
    POLL_MS,
  );
  const refresh = campaigns.refresh;
  const create = useCallback(
    async (req: CreateCampaignRequest) => {
      const created = await api.createCampaign(req);
      refresh();
      return created;
    },
    [api, refresh],
  );
  const page = campaigns.data ?? [];

  return (
    <main className="page campaigns-page" data-testid="campaigns">
      <section className="panel" aria-label="New campaign">
        <h2>New campaign</h2>
        <CampaignForm scenarios={scenarios.data} onCreate={create} userRole={userRole} />
      </section>
      <section className="panel" aria-label="Campaigns">
        <h2>Campaigns</h2>
        <form className="filters" onSubmit={(e) => e.preventDefault()}>
          <SelectField
            label="Scenario"
            testId="campaign-filter-scenario"
            value={scenario}
            options={scenarioChoices(scenarios.data)}
            onChange={filter(setScenario)}
            any="any"
          />
          <SelectField
            label="Method"
            testId="campaign-filter-method"
            value={method}
            options={allMethods(scenarios.data)}
            onChange={filter(setMethod)}
            any="any"
          />
          <SelectField
            label="Sampling"
            testId="campaign-filter-sampling"
            value={sampling}
            options={SAMPLINGS}
            onChange={filter((v) => setSampling(v as Sampling | ""))}
            any="any"
          />
        </form>
        {campaigns.error && <p className="error">Campaigns not updated: {campaigns.error}</p>}
        {!campaigns.data ? (
          <p className="muted">Loading campaigns…</p>
        ) : (
          <CampaignList campaigns={page} />
        )}
        <Pager offset={offset} pageSize={PAGE} count={page.length} onOffset={setOffset} />
      </section>
    </main>
  );
}
