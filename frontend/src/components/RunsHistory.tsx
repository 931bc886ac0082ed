import type { Run } from "../api/types";
import {
  DASH,
  formatParams,
  formatPet,
  formatSeconds,
  formatTimestamp,
  formatValue,
} from "../lib/format";

interface Props {
  runs: Run[] | null;
  error: string | null;
  title?: string;
}

/** Runs as a table, newest first as the backend sends them; each links to its detail. */
export function RunsHistory({ runs, error, title = "Runs" }: Props) {
  return (
    <section className="panel" aria-label={title}>
      <h2>
        {title} <a href="#/history">all runs…</a>
      </h2>
      {error && <p className="error">Runs not updated: {error}</p>}
      {!runs ? <p className="muted">Loading runs…</p> : <RunsTable runs={runs} />}
    </section>
  );
}

/**
 * The run's campaign (a link) and its requested ψ*, or a dash for a run of its own. `compact`
 * (the queue, where width is short) puts ψ* in the tooltip only.
 */
export function CampaignCell({ run, compact = false }: { run: Run; compact?: boolean }) {
  if (run.campaign_id === null) return <>{DASH}</>;
  const psi = run.psi_target_s === null ? null : `ψ* ${formatValue(run.psi_target_s, 2, "s")}`;
  return (
    <>
      <a
        href={`#/campaigns/${run.campaign_id}`}
        title={`campaign ${run.campaign_id}${psi ? `, ${psi}` : ""}`}
      >
        C{run.campaign_id}
      </a>
      {psi && !compact && (
        <span className="muted" title="requested signed PET ψ*">
          {" "}
          {psi}
        </span>
      )}
    </>
  );
}

export function RunsTable({ runs }: { runs: Run[] }) {
  if (runs.length === 0) return <p className="muted">No runs.</p>;
  return (
    <table className="dense">
      <thead>
        <tr>
          <th>run</th>
          <th>campaign</th>
          <th>scenario</th>
          <th>method</th>
          <th>concrete values</th>
          <th>state</th>
          <th>created</th>
          <th>ended</th>
          <th>result</th>
          <th title="|ψ − ψ*|: how far the measured signed PET is from the requested one (troublemaker)">
            PET error
          </th>
          <th>first</th>
          <th title="the predicted ψ of the run's closest prediction (> 0: the VUT first)">
            closest pred. ψ
          </th>
          <th>abort reason</th>
        </tr>
      </thead>
      <tbody>
        {runs.map((run) => (
          <tr key={run.id} data-testid={`run-${run.id}`}>
            <td className="num">
              <a href={`#/runs/${run.id}`} data-testid={`open-run-${run.id}`}>
                #{run.id}
              </a>
            </td>
            <td data-testid={`run-campaign-${run.id}`}>
              <CampaignCell run={run} />
            </td>
            <td>{run.scenario_key}</td>
            <td>{run.method}</td>
            <td className="params-cell" title={formatParams(run.params)}>
              {formatParams(run.params)}
            </td>
            <td>
              <span className={`badge run-${run.state}`}>{run.state}</span>
            </td>
            <td className="time">{formatTimestamp(run.created_at)}</td>
            <td className="time">{formatTimestamp(run.ended_at)}</td>
            <td className="num" data-testid={`run-result-${run.id}`}>
              {formatPet(run.result)}
            </td>
            <td className="num" data-testid={`run-pet-error-${run.id}`}>
              {formatSeconds(run.result?.pet_error_s)}
            </td>
            <td>{run.result?.first ?? DASH}</td>
            <td className="num">{formatSeconds(run.result?.min_predicted_psi_s)}</td>
            <td className={run.abort_reason ? "error reason-cell" : "reason-cell"}>
              {run.abort_reason ?? DASH}
            </td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}
