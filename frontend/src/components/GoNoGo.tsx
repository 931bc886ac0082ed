import { useState } from "react";
import { errorText } from "../api/client";
import type { GoCheckName, GoNoGo } from "../api/types";
import { formatTimestamp } from "../lib/format";
import { hasRole, roleHint } from "../lib/roles";

/** The checks' column headers, in the backend's order (backend/field/gonogo.py). */
const CHECK_LABELS: Record<GoCheckName, string> = {
  online: "online",
  rtk_fixed: "RTK fixed",
  fresh: "fresh",
  start_pose: "start pose",
  link: "link",
  clock: "clock",
  geofence: "geofence",
};
const CHECKS = Object.keys(CHECK_LABELS) as GoCheckName[];

interface Props {
  gonogo: GoNoGo;
  userRole?: string;
  /** Confirms exactly the go/no-go shown (its run and generation); absent: no button. */
  onConfirm?: (runId: number, generation: number) => Promise<unknown>;
}

/**
 * Before arming: per participant every check green or red, each red one with its reason, and
 * the instructor's confirmation of this go/no-go. The button sends the generation on screen,
 * so a go/no-go that changed meanwhile is refused rather than confirmed unseen.
 */
export function GoNoGoPanel({ gonogo, userRole, onConfirm }: Props) {
  const [error, setError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  if (gonogo.run_id === null) return null;
  const runId = gonogo.run_id;
  const reasons = gonogo.participants.flatMap((p) =>
    p.checks
      .filter((c) => !c.ok && c.reason)
      .map((c) => ({ key: `${p.id}-${c.name}`, text: c.reason })),
  );
  const allowed = hasRole(userRole, "instructor");
  const confirm = async () => {
    if (!onConfirm) return;
    setBusy(true);
    setError(null);
    try {
      await onConfirm(runId, gonogo.generation);
    } catch (e) {
      setError(errorText(e));
    } finally {
      setBusy(false);
    }
  };
  return (
    <div
      className="gonogo"
      data-testid="gonogo"
      data-go={gonogo.go}
      data-generation={gonogo.generation}
    >
      <p className={gonogo.go ? "ok" : "bad"} data-testid="gonogo-verdict">
        <strong>{gonogo.go ? "GO" : "NO-GO"}</strong> for run #{runId}
        {gonogo.confirmed
          ? `: confirmed by ${gonogo.confirmed_by} at ${formatTimestamp(gonogo.confirmed_at)}`
          : gonogo.go && gonogo.required
            ? ": an instructor confirms before it arms"
            : ""}
      </p>
      <table className="dense">
        <thead>
          <tr>
            <th>id</th>
            {CHECKS.map((c) => (
              <th key={c}>{CHECK_LABELS[c]}</th>
            ))}
          </tr>
        </thead>
        <tbody>
          {gonogo.participants.map((p) => (
            <tr key={p.id} data-testid={`gonogo-${p.id}`}>
              <td>{p.id}</td>
              {CHECKS.map((name) => {
                const check = p.checks.find((c) => c.name === name);
                return (
                  <td
                    key={name}
                    className={check?.ok ? "ok" : "bad"}
                    title={check?.reason ?? undefined}
                    data-testid={`gonogo-${p.id}-${name}`}
                  >
                    {check?.ok ? "✓" : "✗"}
                  </td>
                );
              })}
            </tr>
          ))}
        </tbody>
      </table>
      {reasons.length > 0 && (
        <ul className="gonogo-reasons" data-testid="gonogo-reasons">
          {reasons.map((r) => (
            <li key={r.key} className="bad">
              {r.text}
            </li>
          ))}
        </ul>
      )}
      {onConfirm && gonogo.required && !gonogo.confirmed && (
        <button
          type="button"
          data-testid="gonogo-confirm"
          disabled={!gonogo.go || !allowed || busy}
          title={
            roleHint(userRole, "instructor") ??
            (gonogo.go ? undefined : (gonogo.reason ?? undefined))
          }
          onClick={confirm}
        >
          Confirm go for run #{runId}
        </button>
      )}
      {error && (
        <p className="error" role="alert" data-testid="gonogo-error">
          {error}
        </p>
      )}
    </div>
  );
}
