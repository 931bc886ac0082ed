import { useState } from "react";
import { errorText } from "../api/client";
import type { Run, UserRole } from "../api/types";
import { DASH, formatParams } from "../lib/format";
import { hasRole, roleHint } from "../lib/roles";
import { canDo, type RunAction } from "../lib/runActions";
import { CampaignCell } from "./RunsHistory";

interface Props {
  runs: Run[] | null;
  error: string | null;
  onAction: (id: number, action: RunAction) => Promise<unknown>;
  /** Every queued run's id in the new order. */
  onReorder?: (runIds: number[]) => Promise<unknown>;
  /** The user's role; controls it does not allow are disabled with the reason. */
  userRole?: string;
}

const LABELS: Record<RunAction, string> = { start: "Start", stop: "Stop", cancel: "Cancel" };
const NEEDS: Record<RunAction, UserRole> = {
  start: "instructor",
  stop: "instructor",
  cancel: "operator",
};

/** The queued ids with the one at `index` moved by `delta` places. */
export function moved(ids: number[], index: number, delta: -1 | 1): number[] {
  const to = index + delta;
  if (to < 0 || to >= ids.length) return ids;
  const out = [...ids];
  [out[index], out[to]] = [out[to] as number, out[index] as number];
  return out;
}

/**
 * The field's queue in the order it will run: the running run, the armed one, then the queued
 * ones, which can be moved up and down (armed and running runs have left the queue proper).
 */
export function QueuePanel({ runs, error, onAction, onReorder, userRole = "admin" }: Props) {
  const [pending, setPending] = useState<string | null>(null);
  const [problem, setProblem] = useState<string | null>(null);
  const queuedIds = (runs ?? []).filter((r) => r.state === "queued").map((r) => r.id);
  const canReorder = onReorder !== undefined && hasRole(userRole, "operator");

  async function attempt(key: string, what: string, fn: () => Promise<unknown>) {
    setPending(key);
    setProblem(null);
    try {
      await fn();
    } catch (e) {
      setProblem(`${what}: ${errorText(e)}`);
    } finally {
      setPending(null);
    }
  }

  const act = (run: Run, action: RunAction) =>
    attempt(`${action}-${run.id}`, `${LABELS[action]} run #${run.id}`, () =>
      onAction(run.id, action),
    );
  const move = (run: Run, delta: -1 | 1) => {
    const index = queuedIds.indexOf(run.id);
    const order = moved(queuedIds, index, delta);
    if (!onReorder || order === queuedIds) return;
    void attempt(`move-${run.id}`, `Move run #${run.id}`, () => onReorder(order));
  };

  return (
    <section className="panel" aria-label="Queue">
      <h2>Queue</h2>
      {error && <p className="error">Queue not updated: {error}</p>}
      {problem && (
        <p className="error" role="alert" data-testid="queue-error">
          {problem}
        </p>
      )}
      {!runs ? (
        <p className="muted">Loading queue…</p>
      ) : runs.length === 0 ? (
        <p className="muted">Queue is empty.</p>
      ) : (
        <table className="dense">
          <thead>
            <tr>
              <th>#</th>
              <th title="run, and its campaign">run</th>
              <th>method</th>
              <th>concrete values</th>
              <th>state</th>
              <th>order</th>
              <th>actions</th>
            </tr>
          </thead>
          <tbody>
            {runs.map((run) => {
              const qi = queuedIds.indexOf(run.id);
              return (
                <tr key={run.id} data-testid={`queue-run-${run.id}`}>
                  <td className="num">{run.queue_position ?? DASH}</td>
                  <td className="num">
                    <a href={`#/runs/${run.id}`}>{run.id}</a>
                    {run.campaign_id !== null && (
                      <span className="muted" data-testid={`queue-campaign-${run.id}`}>
                        {" "}
                        <CampaignCell run={run} compact />
                      </span>
                    )}
                  </td>
                  <td>{run.method}</td>
                  <td className="params-cell" title={formatParams(run.params)}>
                    {formatParams(run.params)}
                  </td>
                  <td>
                    <span className={`badge run-${run.state}`}>{run.state}</span>
                  </td>
                  <td>
                    {qi >= 0 && (
                      <div className="buttons">
                        <button
                          type="button"
                          data-testid={`up-${run.id}`}
                          aria-label={`Move run ${run.id} up`}
                          title={roleHint(userRole, "operator") ?? "run earlier"}
                          disabled={!canReorder || qi === 0 || pending !== null}
                          onClick={() => move(run, -1)}
                        >
                          ↑
                        </button>
                        <button
                          type="button"
                          data-testid={`down-${run.id}`}
                          aria-label={`Move run ${run.id} down`}
                          title={roleHint(userRole, "operator") ?? "run later"}
                          disabled={!canReorder || qi === queuedIds.length - 1 || pending !== null}
                          onClick={() => move(run, 1)}
                        >
                          ↓
                        </button>
                      </div>
                    )}
                  </td>
                  <td>
                    <div className="buttons">
                      {(["start", "stop", "cancel"] as const).map((action) => (
                        <button
                          key={action}
                          type="button"
                          data-testid={`${action}-${run.id}`}
                          className={`action-${action}`}
                          title={roleHint(userRole, NEEDS[action])}
                          disabled={
                            !canDo(run, action) ||
                            !hasRole(userRole, NEEDS[action]) ||
                            pending !== null
                          }
                          onClick={() => act(run, action)}
                        >
                          {LABELS[action]}
                        </button>
                      ))}
                    </div>
                  </td>
                </tr>
              );
            })}
          </tbody>
        </table>
      )}
    </section>
  );
}
