import type { FieldStatus } from "../api/types";
import { DASH } from "../lib/format";
import { classifyAge } from "../lib/staleness";
import type { Received } from "../live/store";

interface Props {
  field: Received<FieldStatus> | null;
  /** Local unix seconds. */
  now: number;
}

/**
 * The backend reports field status at 2 Hz, so a report up to this old is simply the
 * latest one; only beyond it does the report's own age count against the participants.
 * Without this grace every healthy participant would flicker amber between reports.
 */
export const FIELD_REPORT_PERIOD_S = 0.5;

/**
 * Participants as last reported. Once reports stop arriving, the ages keep growing locally,
 * so a silent field turns amber, then red, instead of looking frozen-fresh.
 */
export function FieldPanel({ field, now }: Props) {
  const since = field ? Math.max(0, now - field.receivedAt - FIELD_REPORT_PERIOD_S) : 0;
  return (
    <section className="panel" aria-label="Field">
      <h2>Field</h2>
      {!field ? (
        <p className="muted">No field status yet.</p>
      ) : field.value.participants.length === 0 ? (
        <p className="muted">No participants.</p>
      ) : (
        <table className="dense">
          <thead>
            <tr>
              <th>id</th>
              <th>role</th>
              <th>online</th>
              <th>last msg</th>
              <th>rate</th>
              <th>ready</th>
              <th>mode</th>
            </tr>
          </thead>
          <tbody>
            {field.value.participants.map((p) => {
              const age = p.age_s === null ? null : p.age_s + since;
              const fresh = classifyAge(age);
              return (
                <tr key={p.id} data-testid={`participant-${p.id}`}>
                  <td>{p.id}</td>
                  <td>{p.role}</td>
                  <td className={p.online ? "ok" : "bad"}>{p.online ? "online" : "offline"}</td>
                  <td className={`age age-${fresh}`} data-testid={`age-${p.id}`} data-fresh={fresh}>
                    {age === null ? DASH : `${age.toFixed(1)} s`}
                    {fresh === "stale" ? " stale" : ""}
                  </td>
                  <td className="num">{p.rate_hz.toFixed(1)} Hz</td>
                  <td className={p.ready ? "ok" : "bad"}>{p.ready ? "ready" : "not ready"}</td>
                  <td>{p.mode ?? DASH}</td>
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
    </section>
  );
}
