import { useState } from "react";
import { errorText } from "../api/client";
import type { Run } from "../api/types";
import { DASH } from "../lib/format";
import { canDo, type RunAction } from "../lib/runActions";

interface Props {
  runs: Run[] | null;
  error: string | null;
  onAction: (id: number, action: RunAction) => Promise<unknown>;
}

const LABELS: Record<RunAction, string> = { start: "Start", stop: "Stop", cancel: "Cancel" };

export function QueuePanel({ runs, error, onAction }: Props) {
  const [pending, setPending] = useState<string | null>(null);
  const [problem, setProblem] = useState<string | null>(null);

  async function act(run: Run, action: RunAction) {
    setPending(`${action}-${run.id}`);
    setProblem(null);
    try {
      await onAction(run.id, action);
    } catch (e) {
      setProblem(`${LABELS[action]} run #${run.id}: ${errorText(e)}`);
    } finally {
      setPending(null);
    }
  }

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
              <th>run</th>
              <th>method</th>
              <th>state</th>
              <th>actions</th>
            </tr>
          </thead>
          <tbody>
            {runs.map((run) => (
              <tr key={run.id} data-testid={`queue-run-${run.id}`}>
                <td className="num">{run.queue_position ?? DASH}</td>
                <td className="num">{run.id}</td>
                <td>{run.method}</td>
                <td>
                  <span className={`badge run-${run.state}`}>{run.state}</span>
                </td>
                <td className="actions">
                  {(["start", "stop", "cancel"] as const).map((action) => (
                    <button
                      key={action}
                      type="button"
                      data-testid={`${action}-${run.id}`}
                      className={`action-${action}`}
                      disabled={!canDo(run, action) || pending !== null}
                      onClick={() => act(run, action)}
                    >
                      {LABELS[action]}
                    </button>
                  ))}
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </section>
  );
}
