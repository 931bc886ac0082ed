import { useCallback, useState } from "react";
import type { ApiClient } from "../api/client";
import { formatTimestamp } from "../lib/format";
import { usePolling } from "../lib/hooks";

interface Props {
  api: ApiClient;
}

const LIMITS = [100, 200, 500, 2000] as const;
const POLL_MS = 5000;

/** Every write request the backend took: who, what, from where, how it ended. */
export function AuditView({ api }: Props) {
  const [actor, setActor] = useState("");
  const [limit, setLimit] = useState<number>(200);
  const audit = usePolling(
    useCallback(
      () => api.audit(actor.trim() ? { limit, actor: actor.trim() } : { limit }),
      [api, actor, limit],
    ),
    POLL_MS,
  );
  const rows = audit.data ?? [];
  return (
    <main className="page">
      <section className="panel" aria-label="Audit log">
        <h2>Audit log</h2>
        <form className="filters" onSubmit={(e) => e.preventDefault()}>
          <label>
            Actor
            <input
              data-testid="audit-actor"
              value={actor}
              placeholder="anyone"
              onChange={(e) => setActor(e.target.value)}
            />
          </label>
          <label>
            Last
            <select value={limit} onChange={(e) => setLimit(Number(e.target.value))}>
              {LIMITS.map((n) => (
                <option key={n} value={n}>
                  {n}
                </option>
              ))}
            </select>
          </label>
        </form>
        {audit.error && <p className="error">Audit log not updated: {audit.error}</p>}
        {!audit.data ? (
          <p className="muted">Loading…</p>
        ) : rows.length === 0 ? (
          <p className="muted">No entries.</p>
        ) : (
          <table className="dense" data-testid="audit">
            <thead>
              <tr>
                <th>at</th>
                <th>actor</th>
                <th>role</th>
                <th>request</th>
                <th>status</th>
                <th>client</th>
                <th>duration</th>
              </tr>
            </thead>
            <tbody>
              {rows.map((e) => (
                <tr
                  key={`${e.at}-${e.method}-${e.path}-${e.status}`}
                  className={e.status >= 400 ? "refused" : undefined}
                >
                  <td className="time">{formatTimestamp(e.at, true)}</td>
                  <td>{e.actor ?? "—"}</td>
                  <td>{e.role ?? "—"}</td>
                  <td>
                    <code>
                      {e.method} {e.path}
                    </code>
                  </td>
                  <td className={e.status >= 400 ? "bad num" : "ok num"}>{e.status}</td>
                  <td>{e.client ?? "—"}</td>
                  <td className="num">{e.duration_ms.toFixed(0)} ms</td>
                </tr>
              ))}
            </tbody>
          </table>
        )}
      </section>
    </main>
  );
}
