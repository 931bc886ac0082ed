import { formatSeconds } from "../lib/format";
import { whoFirst } from "../lib/psi";
import { type RiskShape, riskLevel, riskValue, SEVERE_RISK } from "../lib/risk";
import { VEHICLE_STALE_AFTER_S } from "../lib/staleness";
import { percentile } from "../lib/stats";
import type { LiveStore } from "../live/store";

interface Props {
  store: LiveStore;
  /** Local unix seconds (the UI tick). */
  now: number;
  /** The ψ* the game is asked for (s); null for the baseline. */
  targetPetS?: number | null;
  /** The ψ the game was told, when a campaign's calibration moved it off ψ* (s). */
  commandPetS?: number | null;
  /** The scenario's m and n (from the API); null until it has loaded: no risk shown yet. */
  risk: RiskShape | null;
}

/** The worker's cycle (backend/worker/executor.py CYCLE_S): a planner slower than this overruns. */
export const PLANNER_BUDGET_MS = 100;
/** Planner timing is summarised over this many seconds. */
const TIMING_WINDOW_S = 10;

function RiskGauge({ risk, stale }: { risk: number | null; stale: boolean }) {
  const level = stale ? "none" : riskLevel(risk);
  const pct = risk === null ? 0 : Math.round(risk * 100);
  return (
    <div
      className={`risk risk-${level}`}
      data-testid="risk-gauge"
      data-risk={risk === null ? "" : risk.toFixed(3)}
      data-level={level}
      title="risk r(ψ) = 1 − (ψ² + (m − n)ψ)/(m n), m = n = 6 s, from the predicted PET"
    >
      <span className="risk-label">risk</span>
      <div className="risk-bar" aria-hidden="true">
        <div className="risk-fill" style={{ width: `${pct}%` }} />
        <div className="risk-severe-mark" style={{ left: `${SEVERE_RISK * 100}%` }} />
      </div>
      <strong className="risk-value">{risk === null ? "—" : risk.toFixed(2)}</strong>
      {level === "severe" && <span className="risk-severe">SEVERE</span>}
    </div>
  );
}

/**
 * The planner's alarms, one per target whose latest frame carries one (the worker keeps it on
 * while a standoff at the conflict area lasts and a few seconds after; a run it ended keeps
 * its last frame, so the reason stays in view).
 */
function PlannerAlarms({ store }: { store: LiveStore }) {
  const alarms = [...store.planners.values()]
    .map((track) => track.latest.value.alarm)
    .filter((a): a is string => typeof a === "string" && a.length > 0);
  if (alarms.length === 0) return null;
  return (
    <div className="planner-alarm" role="alert" data-testid="planner-alarm">
      {alarms.map((a) => (
        <strong key={a}>{a}</strong>
      ))}
    </div>
  );
}

/**
 * The planner, now: predicted PET and the risk it means, the game's strategy per target, and
 * how long its cycles take. Greyed with its age once the planner goes quiet.
 */
export function PlannerReadout({
  store,
  now,
  targetPetS = null,
  commandPetS = null,
  risk: shape,
}: Props) {
  const planner = store.planner;
  if (!planner) {
    return (
      <div className="planner muted" data-testid="planner">
        planner: no output
      </div>
    );
  }
  const age = now - planner.receivedAt;
  const stale = age > VEHICLE_STALE_AFTER_S;
  const p = planner.value;
  // The signed ψ, as ψ* is: an unsigned PET beside a signed ψ* reads as a miss when it is a hit.
  const psi = p.predicted_psi_s ?? null;
  const risk =
    psi === null || !Number.isFinite(psi) || shape === null
      ? null
      : riskValue(psi, shape.m_s, shape.n_s);

  // The last TIMING_WINDOW_S of the planner's own output (its clock), so the summary does not
  // depend on the clock offset estimated from the vehicles' states.
  const latestT = p.t;
  const cycles: (number | null)[] = [];
  let frames = 0;
  let earliest = latestT;
  for (const track of store.planners.values()) {
    const [ts, ms] = track.cycleMs.toArrays(latestT - TIMING_WINDOW_S);
    frames += ts.length;
    earliest = Math.min(earliest, ts[0] ?? latestT);
    cycles.push(...ms);
  }
  // Over the window, or since the planner started if that is shorter.
  const rateHz = frames / Math.max(1, latestT - earliest);
  const p95 = percentile(cycles, 95);
  const max = percentile(cycles, 100);
  const overruns = cycles.filter((c) => c !== null && c > PLANNER_BUDGET_MS).length;
  const strategies = [...store.planners.values()]
    .map((t) => `${t.id === "plan" ? "" : `${t.id}: `}${t.latest.value.strategy ?? "—"}`)
    .join(", ");

  return (
    <div className={stale ? "planner stale" : "planner"} data-testid="planner">
      <PlannerAlarms store={store} />
      <span>run #{p.run_id}</span>
      <span title="predicted signed PET ψ: > 0 when the VUT passes first, < 0 when the target does">
        predicted ψ <strong data-testid="predicted-pet">{formatSeconds(psi)}</strong>{" "}
        <span data-testid="predicted-who">{whoFirst(psi)}</span>
        {targetPetS !== null && (
          <span className="muted" data-testid="requested-pet" title="requested signed PET ψ*">
            {" "}
            (ψ* {formatSeconds(targetPetS)}: {whoFirst(targetPetS)}
            {commandPetS !== null && (
              <span
                data-testid="commanded-pet"
                title="the ψ the game was told: ψ* corrected by the campaign's calibration"
              >
                , aimed at {formatSeconds(commandPetS)}
              </span>
            )}
            )
          </span>
        )}
      </span>
      <RiskGauge risk={risk} stale={stale} />
      <span title="the game's current strategy per target (the baseline has none)">
        strategy <strong data-testid="strategy">{strategies || "—"}</strong>
      </span>
      <span
        data-testid="planner-timing"
        title={`planner cycle time over the last ${TIMING_WINDOW_S} s; budget ${PLANNER_BUDGET_MS} ms`}
        className={overruns > 0 ? "late" : undefined}
      >
        cycle{" "}
        <strong>
          {p.cycle_ms === null || p.cycle_ms === undefined ? "—" : `${p.cycle_ms.toFixed(0)} ms`}
        </strong>{" "}
        (p95 {p95 === null ? "—" : p95.toFixed(0)}, max {max === null ? "—" : max.toFixed(0)} /{" "}
        {PLANNER_BUDGET_MS} ms, {rateHz.toFixed(1)} Hz
        {overruns > 0 ? `, ${overruns} over budget` : ""})
      </span>
      {stale && <span className="error">stale {age.toFixed(1)} s</span>}
    </div>
  );
}
