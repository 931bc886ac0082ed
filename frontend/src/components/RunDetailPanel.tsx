import type { PlannerSummary, RunDetail, RunResult, Spread, StandoffSummary } from "../api/types";
import {
  DASH,
  formatParams,
  formatSeconds,
  formatTimestamp,
  formatValidity,
  formatValue,
} from "../lib/format";
import { formatPsi } from "../lib/psi";

interface Props {
  run: RunDetail;
}

/** Seconds after `t0`, "+12.3 s", or a dash. */
function since(t: number | null | undefined, t0: number | null): string {
  if (t === null || t === undefined || t0 === null) return DASH;
  return `+${(t - t0).toFixed(1)} s`;
}

function spread(s: Spread): string {
  const ms = (v: number | null | undefined) =>
    v === null || v === undefined ? DASH : v.toFixed(1);
  return `${ms(s.median)} / ${ms(s.p99)} / ${ms(s.max)} ms`;
}

/** The game's rows: what it was asked (ψ*), how close it came, and how its planner did. */
function troublemakerRows(result: RunResult): Array<[string, string, string?]> {
  if (result.target_pet_s === undefined || result.target_pet_s === null) return [];
  const rows: Array<[string, string, string?]> = [
    ["requested ψ*", formatSeconds(result.target_pet_s, 3), "target-pet"],
    ["PET error |ψ − ψ*|", formatSeconds(result.pet_error_s, 3), "pet-error"],
  ];
  const command = result.psi_command_s;
  if (command !== undefined && command !== null && command !== result.target_pet_s) {
    // A calibrating campaign told the game another ψ than it asked for (docs/method.md §9).
    rows.splice(1, 0, ["game aimed at (calibrated)", formatSeconds(command, 3), "psi-command"]);
  }
  const p: PlannerSummary | null | undefined = result.planner;
  if (!p) return rows;
  const strategies = Object.entries(p.strategies)
    .map(([s, n]) => `${s} ${n}`)
    .join(", ");
  rows.push(
    [
      "strategy (cycles)",
      `${strategies || DASH}${p.final_strategy ? `; last ${p.final_strategy}` : ""}`,
      "strategies",
    ],
    ["planner cycles", String(p.cycles)],
    ["cycle time median / p99 / max", spread(p.cycle_ms), "cycle-ms"],
    ["solve time median / p99 / max", spread(p.solve_ms)],
    [
      "failed solves / fallbacks",
      `${p.failed_solves} / ${p.fallbacks}${p.last_failure ? ` (last: ${p.last_failure})` : ""}`,
    ],
  );
  return rows;
}

function standoffText(target: string, s: StandoffSummary): string {
  const at = (t: number | null) => (t === null ? DASH : `${t.toFixed(1)} s`);
  const head = `standoff at the conflict area: both at rest from ${at(s.began_at_s)}, target ${target} chose to ${s.action} at ${at(s.decided_at_s)}`;
  if (s.unresolved_at_s !== null)
    return `${head}; unresolved at ${at(s.unresolved_at_s)}, run stopped`;
  if (s.resolved_at_s !== null) return `${head}; resolved at ${at(s.resolved_at_s)}`;
  return head;
}

/** A standoff the target had to resolve (docs/method.md §10): the run page says so loudly. */
function StandoffNotice({ result }: { result: RunResult }) {
  const standoffs = Object.entries(result.standoff ?? {});
  if (standoffs.length === 0) return null;
  return (
    <div className="planner-alarm" role="alert" data-testid="result-standoff">
      {standoffs.map(([target, s]) => (
        <strong key={target}>{standoffText(target, s)}</strong>
      ))}
    </div>
  );
}

function ResultTable({ result, startedAt }: { result: RunResult; startedAt: number | null }) {
  const samples = result.samples
    ? Object.entries(result.samples)
        .map(([pid, n]) => `${pid}: ${n}`)
        .join(", ")
    : DASH;
  const rows: Array<[string, string, string?]> = [
    ["measured PET (min |ψ|)", formatSeconds(result.min_pet_s, 3), "min-pet"],
    ["signed PET ψ (> 0: VUT first)", formatSeconds(result.signed_pet_s, 3)],
    ["first through the conflict area", result.first ?? DASH],
    ["closest predicted ψ", formatPsi(result.min_predicted_psi_s, 3), "min-predicted-psi"],
    ["validity", formatValidity(result.valid, [result.invalid_reason]), "valid"],
    ["trigger fired", since(result.trigger_t_s, startedAt)],
    ["end reason", result.end_reason ?? DASH],
    ["samples used", samples],
    ...troublemakerRows(result),
  ];
  return (
    <>
      <StandoffNotice result={result} />
      <table className="dense kv">
        <tbody>
          {rows.map(([k, v, id]) => (
            <tr key={k}>
              <th>{k}</th>
              <td data-testid={id ? `result-${id}` : undefined}>{v}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </>
  );
}

/** One run: what was asked, what happened (events), what was measured (result, metrics). */
export function RunDetailPanel({ run }: Props) {
  const t0 = run.created_at;
  return (
    <div className="run-detail">
      <section className="panel" aria-label="Run">
        <h2>
          Run #{run.id}{" "}
          <span className={`badge run-${run.state}`} data-testid="run-state">
            {run.state}
          </span>
        </h2>
        <table className="dense kv">
          <tbody>
            <tr>
              <th>logical scenario</th>
              <td>{run.scenario_key}</td>
            </tr>
            <tr>
              <th>method</th>
              <td>{run.method}</td>
            </tr>
            <tr>
              <th>concrete values</th>
              <td>{formatParams(run.params)}</td>
            </tr>
            <tr>
              <th>scheduled</th>
              <td>
                {formatTimestamp(run.created_at)} by {run.created_by ?? DASH}
              </td>
            </tr>
            <tr>
              <th>started / ended</th>
              <td>
                {formatTimestamp(run.started_at)} / {formatTimestamp(run.ended_at)}
                {run.started_at !== null && run.ended_at !== null
                  ? ` (${(run.ended_at - run.started_at).toFixed(1)} s)`
                  : ""}
              </td>
            </tr>
            {run.abort_reason && (
              <tr>
                <th>abort reason</th>
                <td className="error">{run.abort_reason}</td>
              </tr>
            )}
          </tbody>
        </table>
      </section>
      <section className="panel" aria-label="Result">
        <h2>Result</h2>
        {run.result ? (
          <ResultTable result={run.result} startedAt={run.started_at} />
        ) : (
          <p className="muted">No result (yet).</p>
        )}
      </section>
      <section className="panel" aria-label="Metrics">
        <h2>Metrics</h2>
        {run.metrics.length === 0 ? (
          <p className="muted">No metrics recorded.</p>
        ) : (
          <table className="dense" data-testid="metrics">
            <thead>
              <tr>
                <th>criterion</th>
                <th>value</th>
                <th>expected</th>
                <th>units</th>
              </tr>
            </thead>
            <tbody>
              {run.metrics.map((m) => (
                <tr key={m.name} data-testid={`metric-${m.name}`}>
                  <td>{m.name}</td>
                  <td className="num">{formatValue(m.value, 3)}</td>
                  <td className="num">{formatValue(m.expected, 3)}</td>
                  <td>{m.units ?? DASH}</td>
                </tr>
              ))}
            </tbody>
          </table>
        )}
      </section>
      <section className="panel" aria-label="Events">
        <h2>Events</h2>
        <ol className="timeline" data-testid="events">
          {run.events.map((e) => (
            <li key={`${e.at}-${e.to_state}`} data-testid={`event-${e.to_state}`}>
              <span className="time">{formatTimestamp(e.at)}</span>{" "}
              <span className="muted">{since(e.at, t0)}</span>{" "}
              <span className={`badge run-${e.to_state}`}>{e.to_state}</span>{" "}
              {e.from_state ? <span className="muted">from {e.from_state}</span> : null} by{" "}
              {e.actor}
              {e.reason ? `: ${e.reason}` : ""}
            </li>
          ))}
        </ol>
      </section>
    </div>
  );
}
