import { useState } from "react";
import { errorText } from "../api/client";
import type { FieldStatus, Run } from "../api/types";
import { hasRole, roleHint } from "../lib/roles";
import { canDo, type RunAction } from "../lib/runActions";
import { type Status, statusProps } from "../lib/status";

interface Props {
  /** The field's active run (armed or running), if any. */
  run: Run | null;
  field: FieldStatus | null;
  userRole: string;
  onAction: (id: number, action: RunAction) => Promise<unknown>;
  /** Clears a latched emergency stop. */
  onReset: () => Promise<unknown>;
  /** The go after an e-stop reset or a restart: lifts the hold, so the field may arm. */
  onConfirm: () => Promise<unknown>;
}

/**
 * The instructor's buttons for the run on the field: Start once it is armed, Stop while it
 * runs, Reset after an emergency stop (which latches: nothing moves until then), and the
 * go/no-go after it (nothing arms until an instructor confirms). The emergency stop itself is
 * in the header, on every view.
 */
export function LiveControls({ run, field, userRole, onAction, onReset, onConfirm }: Props) {
  const [busy, setBusy] = useState(false);
  const [message, setMessage] = useState<Status | null>(null);
  const instructor = hasRole(userRole, "instructor");
  const hint = roleHint(userRole, "instructor");
  const latched = field?.estop_latched ?? false;
  const held = !latched && (field?.hold_reason ?? null) !== null;

  async function attempt(what: string, fn: () => Promise<unknown>) {
    setBusy(true);
    setMessage(null);
    try {
      await fn();
      setMessage({ ok: true, text: `${what}: sent` });
    } catch (e) {
      setMessage({ ok: false, text: `${what}: ${errorText(e)}` });
    } finally {
      setBusy(false);
    }
  }

  const runButton = (action: RunAction, label: string) => (
    <button
      type="button"
      className={`action-${action}`}
      data-testid={`live-${action}`}
      title={hint ?? (run ? `${label} run #${run.id}` : "no active run")}
      disabled={busy || !instructor || !run || !canDo(run, action)}
      onClick={() => run && attempt(`${label} run #${run.id}`, () => onAction(run.id, action))}
    >
      {label}
    </button>
  );

  return (
    <div className="live-controls" data-testid="live-controls">
      {runButton("start", "Start")}
      {runButton("stop", "Stop")}
      <button
        type="button"
        className={latched ? "action-reset latched" : "action-reset"}
        data-testid="field-reset"
        title={
          hint ??
          (latched
            ? "Clear the emergency stop; the field then returns everyone to the start poses"
            : "Nothing to reset: no emergency stop is latched")
        }
        disabled={busy || !instructor || !latched}
        onClick={() => attempt("Reset", onReset)}
      >
        Reset e-stop
      </button>
      <button
        type="button"
        className={held ? "action-confirm held" : "action-confirm"}
        data-testid="field-confirm"
        title={
          hint ??
          (held
            ? `Go: ${field?.hold_reason ?? ""}`
            : latched
              ? "Reset the e-stop first"
              : "Nothing to confirm: the field is not on hold")
        }
        disabled={busy || !instructor || !held}
        onClick={() => attempt("Confirm re-arm", onConfirm)}
      >
        Confirm re-arm
      </button>
      {message && <span {...statusProps(message.ok)}>{message.text}</span>}
    </div>
  );
}
