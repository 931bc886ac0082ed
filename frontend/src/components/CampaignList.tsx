import type { Campaign, CampaignProgress, CampaignSpec } from "../api/types";
import { DASH, formatTimestamp, formatValue } from "../lib/format";

/** "ψ* = −1.50 s", "q = ½N(±1.70, 0.50²) s" or "p": what each run's ψ* is drawn from. */
export function describeSampling(spec: CampaignSpec): string {
  switch (spec.sampling) {
    case "fixed":
      return `ψ* = ${formatValue(spec.pet_s, 2, "s")}`;
    case "proposal":
      return `q = ½N(±${formatValue(spec.proposal_mean_s)}, ${formatValue(spec.proposal_std_s)}²) s`;
    case "naturalistic":
      return "ψ* ~ p (naturalistic)";
  }
}

/** Ended runs over all runs, as a bar with the counts by state in its tooltip. */
export function ProgressBar({ progress, testId }: { progress: CampaignProgress; testId?: string }) {
  const ended = progress.completed + progress.aborted + progress.cancelled;
  const share = progress.total > 0 ? ended / progress.total : 0;
  const counts = (["completed", "aborted", "cancelled", "running", "armed", "queued"] as const)
    .filter((s) => progress[s] > 0)
    .map((s) => `${progress[s]} ${s}`)
    .join(", ");
  return (
    <span className="progress" title={counts || "no runs"} data-testid={testId}>
      <span className="progress-bar" aria-hidden="true">
        <span className="progress-done" style={{ width: `${(share * 100).toFixed(1)}%` }} />
      </span>
      <span className="progress-text">
        {ended} / {progress.total} ended
        {progress.completed !== ended ? ` (${progress.completed} completed)` : ""}
      </span>
    </span>
  );
}

/** Campaigns, newest first as the backend sends them; each links to its page. */
export function CampaignList({ campaigns }: { campaigns: Campaign[] }) {
  if (campaigns.length === 0) return <p className="muted">No campaigns.</p>;
  return (
    <table className="dense">
      <thead>
        <tr>
          <th>campaign</th>
          <th>scenario</th>
          <th>method</th>
          <th>sampling</th>
          <th>ψ* from</th>
          <th>runs</th>
          <th>seed</th>
          <th>progress</th>
          <th>status</th>
          <th>created</th>
          <th>by</th>
        </tr>
      </thead>
      <tbody>
        {campaigns.map((c) => (
          <tr key={c.id} data-testid={`campaign-row-${c.id}`}>
            <td className="num">
              <a href={`#/campaigns/${c.id}`} data-testid={`open-campaign-${c.id}`}>
                #{c.id}
              </a>
            </td>
            <td>{c.spec.scenario_key}</td>
            <td>{c.spec.method}</td>
            <td>{c.spec.sampling}</td>
            <td>{describeSampling(c.spec)}</td>
            <td className="num">{c.spec.runs}</td>
            <td className="num">{c.spec.seed}</td>
            <td>
              <ProgressBar progress={c.progress} />
            </td>
            <td>
              <span className={`badge campaign-${c.status}`}>{c.status}</span>
            </td>
            <td className="time">{formatTimestamp(c.created_at)}</td>
            <td>{c.created_by ?? DASH}</td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}
