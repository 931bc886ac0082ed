import type { LinkSummary } from "../api/types";
import { formatValue } from "../lib/format";

interface Props {
  /** The run's links (`GET /api/runs/{id}/links`); null while they load. */
  links: LinkSummary[] | null;
}

/**
 * What the bridge measured of each participant's link during the run: the state rate, the
 * one-way latency, the states lost (or sent twice) and the round trip of commands. A row with
 * lost states has its count marked, so a result drawn from a bad link is not taken at face value.
 */
export function LinkStatsTable({ links }: Props) {
  return (
    <section className="panel" aria-label="Links">
      <h2>Links</h2>
      {links === null ? (
        <p className="muted">loading…</p>
      ) : links.length === 0 ? (
        <p className="muted" data-testid="links-empty">
          no link statistics for this run
        </p>
      ) : (
        <table className="dense">
          <thead>
            <tr>
              <th title="participant">id</th>
              <th>rate</th>
              <th>latency p50</th>
              <th>latency p99</th>
              <th>states</th>
              <th>lost</th>
              <th title="states received twice">dupl.</th>
              <th title="restarts of the participant's link">restarts</th>
              <th>rtt p50</th>
              <th>rtt max</th>
              <th title="commands not acknowledged">unack.</th>
            </tr>
          </thead>
          <tbody>
            {links.map((l) => (
              <tr key={l.participant} data-testid={`link-${l.participant}`}>
                <td>{l.participant}</td>
                <td className="num">{formatValue(l.rate_hz, 1, "Hz")}</td>
                <td className="num">{formatValue(l.latency_ms_p50, 1, "ms")}</td>
                <td className="num">{formatValue(l.latency_ms_p99, 1, "ms")}</td>
                <td className="num">{l.states}</td>
                <td
                  className={l.lost > 0 ? "num late" : "num"}
                  data-testid={`lost-${l.participant}`}
                >
                  {l.lost}
                </td>
                <td className="num">{l.duplicates}</td>
                <td className="num">{l.restarts}</td>
                <td className="num">{formatValue(l.rtt_ms_p50, 1, "ms")}</td>
                <td className="num">{formatValue(l.rtt_ms_max, 1, "ms")}</td>
                <td className="num">{l.unacked}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </section>
  );
}
