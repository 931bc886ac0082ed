import { type FormEvent, useEffect, useState } from "react";
import { errorText } from "../api/client";
import {
  type CampaignDetail,
  type CreateCampaignRequest,
  SAMPLINGS,
  type Sampling,
  type Scenario,
} from "../api/types";
import { roleHint } from "../lib/roles";
import { scenarioChoices } from "../lib/scenarios";
import { type Status, statusProps } from "../lib/status";
import { SelectField } from "./SelectField";

interface Props {
  scenarios: Scenario[] | null;
  onCreate: (req: CreateCampaignRequest) => Promise<CampaignDetail>;
  userRole?: string;
}

/** The backend's bounds (backend/campaigns/schemas.py). */
export const MAX_CAMPAIGN_RUNS = 200;
export const MAX_SIMULATED_RUNS = 10_000;
const MAX_ROUND_SIZE = 1000;
/** The built-in simulated VUTs (sim/vut.py). */
export const SIMULATED_VUTS = ["cautious", "nominal", "assertive"];
export type Where = "field" | "simulation";
const WHERE_HELP: Record<Where, string> = {
  field: "one real-time run per draw on the test field, each started by an instructor",
  simulation:
    "every draw simulated in lockstep by the job queue's workers (as fast as they go); no field, no Start",
};
const MAX_SEED = 2 ** 31 - 1;
const PET_BOUND_S = 30;
const MIN_PROPOSAL_STD_S = 0.05;
const MAX_START_SPREAD_M = 30;
/** The proposal q the backend uses when mean or std are left empty. */
export const DEFAULT_PROPOSAL = { mean_s: 1.6, std_s: 0.4 };

const SAMPLING_HELP: Record<Sampling, string> = {
  fixed: "every run asks for the same ψ* (accuracy, as in Table II); no weights",
  naturalistic: "ψ* drawn from the naturalistic PET density p (weight 1)",
  proposal:
    "ψ* drawn from q = 0.92·½[N(−c, σ²) + N(c, σ²)] + 0.08·N(0, 1), a normal around the severe region of each passing order and a little over the centre, weighted p/q",
};

export interface CampaignInputs {
  scenario_key: string;
  method: string;
  sampling: Sampling;
  pet_s: string;
  proposal_mean_s: string;
  proposal_std_s: string;
  runs: string;
  seed: string;
  /** Correct the ψ commanded to the planner by what earlier runs realised (docs/method.md §9). */
  calibrate: boolean;
  /** Move each target start by up to ± this many metres from the one ψ* asks for. */
  start_spread_m: string;
  where: Where;
  /** Simulation: the simulated VUT. */
  vut: string;
  /** Simulation: draws per calibration round (a round's draws run in parallel). */
  round_size: string;
}

function number(raw: string): number | null {
  const t = raw.trim();
  if (t === "") return null;
  const v = Number(t);
  return Number.isFinite(v) ? v : Number.NaN;
}

/**
 * The request for the inputs, or the first problem in an operator's words. Only the fields
 * the sampling mode uses are sent: ψ* for `fixed`, mean and std of q for `proposal`.
 */
export function campaignRequest(
  inputs: CampaignInputs,
): { request: CreateCampaignRequest } | { error: string } {
  const simulated = inputs.where === "simulation";
  const maxRuns = simulated ? MAX_SIMULATED_RUNS : MAX_CAMPAIGN_RUNS;
  const runs = number(inputs.runs);
  if (runs === null || !Number.isInteger(runs) || runs < 1 || runs > maxRuns) {
    return { error: `Runs: a whole number from 1 to ${maxRuns}` };
  }
  const seed = number(inputs.seed);
  if (seed === null || !Number.isInteger(seed) || seed < 0 || seed > MAX_SEED) {
    return { error: `Seed: a whole number from 0 to ${MAX_SEED}` };
  }
  const spread = number(inputs.start_spread_m) ?? 0;
  if (!(spread >= 0 && spread <= MAX_START_SPREAD_M)) {
    return { error: `Start spread: metres from 0 to ${MAX_START_SPREAD_M}` };
  }
  const request: CreateCampaignRequest = {
    scenario_key: inputs.scenario_key,
    method: inputs.method,
    sampling: inputs.sampling,
    runs,
    seed,
    calibrate: inputs.calibrate,
    start_spread_m: spread,
  };
  // A field campaign's request is as it always was (where defaults to the field).
  if (simulated) {
    request.where = "simulation";
    const size = number(inputs.round_size);
    if (size === null || !Number.isInteger(size) || size < 1 || size > MAX_ROUND_SIZE) {
      return { error: `Round size: a whole number of draws from 1 to ${MAX_ROUND_SIZE}` };
    }
    request.round_size = size;
    request.vut = inputs.vut;
  }
  const inBounds = (v: number) => Math.abs(v) <= PET_BOUND_S;
  if (inputs.sampling === "fixed") {
    const pet = number(inputs.pet_s);
    if (pet === null) return { error: "ψ*: fixed sampling needs the PET every run asks for" };
    if (!inBounds(pet)) return { error: `ψ*: a number of seconds within ±${PET_BOUND_S}` };
    request.pet_s = pet;
  }
  if (inputs.sampling === "proposal") {
    const mean = number(inputs.proposal_mean_s);
    const std = number(inputs.proposal_std_s);
    if (mean !== null) {
      if (!(mean >= 0 && mean <= PET_BOUND_S)) {
        return { error: `Proposal centre: a magnitude |ψ| in seconds, 0 to ${PET_BOUND_S}` };
      }
      request.proposal_mean_s = mean;
    }
    if (std !== null) {
      if (!(std >= MIN_PROPOSAL_STD_S && std <= PET_BOUND_S)) {
        return { error: `Proposal std: from ${MIN_PROPOSAL_STD_S} to ${PET_BOUND_S} s` };
      }
      request.proposal_std_s = std;
    }
  }
  return { request };
}

/**
 * Scheduling a campaign: one logical scenario, a method, and how the requested PET ψ* of each
 * run is drawn (docs/exposure.md). The backend draws the concrete scenarios and queues one run
 * per draw; the same request and seed give the same draws.
 */
export function CampaignForm({ scenarios, onCreate, userRole = "admin" }: Props) {
  const [inputs, setInputs] = useState<CampaignInputs>({
    scenario_key: "",
    method: "",
    sampling: "proposal",
    pet_s: "",
    proposal_mean_s: "",
    proposal_std_s: "",
    runs: "20",
    seed: "0",
    calibrate: true,
    start_spread_m: "",
    where: "field",
    vut: "nominal",
    round_size: "10",
  });
  const [message, setMessage] = useState<(Status & { id?: number }) | null>(null);
  const [busy, setBusy] = useState(false);
  const hint = roleHint(userRole, "operator");
  const scenario = scenarios?.find((s) => s.key === inputs.scenario_key) ?? scenarios?.[0] ?? null;
  const set = (patch: Partial<CampaignInputs>) => setInputs((i) => ({ ...i, ...patch }));

  useEffect(() => {
    if (!scenario) return;
    setInputs((i) =>
      i.scenario_key === scenario.key && scenario.methods.includes(i.method)
        ? i
        : { ...i, scenario_key: scenario.key, method: scenario.methods[0] ?? "" },
    );
  }, [scenario]);

  async function submit(e: FormEvent) {
    e.preventDefault();
    const built = campaignRequest(inputs);
    if ("error" in built) {
      setMessage({ ok: false, text: built.error });
      return;
    }
    setBusy(true);
    try {
      const campaign = await onCreate(built.request);
      if (campaign.kind === "lockstep") {
        setMessage({
          ok: true,
          text: `Campaign #${campaign.id}: ${campaign.draws.length} draws queued for the workers`,
          id: campaign.id,
        });
        return;
      }
      const ids = campaign.runs.map((r) => r.id);
      const first = ids[0];
      const last = ids[ids.length - 1];
      const runs = ids.length === 1 ? `run #${first}` : `runs #${first}–#${last}`;
      setMessage({
        ok: true,
        text: `Campaign #${campaign.id}: ${runs} queued`,
        id: campaign.id,
      });
    } catch (err) {
      setMessage({ ok: false, text: errorText(err) });
    } finally {
      setBusy(false);
    }
  }

  if (!scenarios) return <p className="muted">Loading scenarios…</p>;
  if (!scenario) return <p className="muted">The backend offers no scenarios.</p>;
  return (
    <form onSubmit={submit} noValidate className="schedule-form campaign-form">
      <SelectField
        label="Where"
        testId="campaign-where"
        value={inputs.where}
        options={["field", "simulation"]}
        onChange={(v) => set({ where: v as Where })}
      />
      <p className="description" data-testid="campaign-where-help">
        {WHERE_HELP[inputs.where]}
      </p>
      {inputs.where === "simulation" && (
        <>
          <SelectField
            label="Simulated VUT"
            testId="campaign-vut"
            value={inputs.vut}
            options={SIMULATED_VUTS}
            onChange={(v) => set({ vut: v })}
          />
          <label title="the calibration is learnt between rounds: a round's draws run in parallel, each commanded with what the rounds before it realised">
            Round size (draws)
            <input
              data-testid="campaign-round-size"
              type="number"
              min={1}
              max={MAX_ROUND_SIZE}
              step={1}
              value={inputs.round_size}
              onChange={(e) => set({ round_size: e.target.value })}
            />
          </label>
        </>
      )}
      <SelectField
        label="Logical scenario"
        testId="campaign-scenario"
        value={scenario.key}
        options={scenarioChoices(scenarios)}
        onChange={(v) => set({ scenario_key: v })}
      />
      <SelectField
        label="Method"
        testId="campaign-method"
        value={inputs.method}
        options={scenario.methods}
        onChange={(v) => set({ method: v })}
      />
      <SelectField
        label="Sampling"
        testId="campaign-sampling"
        value={inputs.sampling}
        options={SAMPLINGS}
        onChange={(v) => set({ sampling: v as Sampling })}
      />
      <p className="description">{SAMPLING_HELP[inputs.sampling]}</p>
      {inputs.sampling === "fixed" && (
        <label title="signed PET: > 0 when the VUT passes first">
          ψ* (s)
          <input
            data-testid="campaign-pet"
            type="number"
            inputMode="decimal"
            step="any"
            placeholder="e.g. -1.5"
            value={inputs.pet_s}
            onChange={(e) => set({ pet_s: e.target.value })}
          />
        </label>
      )}
      {inputs.sampling === "proposal" && (
        <>
          <label>
            Proposal centre |ψ| (s)
            <input
              data-testid="campaign-proposal-mean"
              type="number"
              inputMode="decimal"
              step="any"
              placeholder={String(DEFAULT_PROPOSAL.mean_s)}
              value={inputs.proposal_mean_s}
              onChange={(e) => set({ proposal_mean_s: e.target.value })}
            />
          </label>
          <label>
            Proposal std (s)
            <input
              data-testid="campaign-proposal-std"
              type="number"
              inputMode="decimal"
              step="any"
              placeholder={String(DEFAULT_PROPOSAL.std_s)}
              value={inputs.proposal_std_s}
              onChange={(e) => set({ proposal_std_s: e.target.value })}
            />
          </label>
        </>
      )}
      <label>
        Runs
        <input
          data-testid="campaign-runs"
          type="number"
          min={1}
          max={inputs.where === "simulation" ? MAX_SIMULATED_RUNS : MAX_CAMPAIGN_RUNS}
          step={1}
          value={inputs.runs}
          onChange={(e) => set({ runs: e.target.value })}
        />
      </label>
      <label title="the same request and seed give the same draws">
        Seed
        <input
          data-testid="campaign-seed"
          type="number"
          min={0}
          step={1}
          value={inputs.seed}
          onChange={(e) => set({ seed: e.target.value })}
        />
      </label>
      <label title="the game, not the start, then has to create the conflict; ψ* and weights do not change">
        Start spread ± (m)
        <input
          data-testid="campaign-start-spread"
          type="number"
          inputMode="decimal"
          min={0}
          max={MAX_START_SPREAD_M}
          step="any"
          placeholder="0"
          value={inputs.start_spread_m}
          onChange={(e) => set({ start_spread_m: e.target.value })}
        />
      </label>
      <label title="methods that aim at ψ* only; errors and weights stay those of ψ*">
        <input
          data-testid="campaign-calibrate"
          type="checkbox"
          checked={inputs.calibrate}
          onChange={(e) => set({ calibrate: e.target.checked })}
        />
        Calibrate the commanded ψ from earlier runs
      </label>
      <button
        type="submit"
        data-testid="campaign-schedule"
        title={hint}
        disabled={busy || !inputs.method || hint !== undefined}
      >
        Schedule campaign
      </button>
      {message && (
        <p {...statusProps(message.ok)} data-testid="campaign-message">
          {message.text}
          {message.id !== undefined && (
            <>
              {" "}
              <a href={`#/campaigns/${message.id}`} data-testid="campaign-created-link">
                open
              </a>
            </>
          )}
        </p>
      )}
    </form>
  );
}
