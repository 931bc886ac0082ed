import { useState } from "react";
import { errorText } from "../api/client";
import type { Estop } from "../api/types";
import type { Status } from "../lib/status";

interface Props {
  /** Sends the e-stop; null when logged out (the e-stop is an authenticated command). */
  onEstop: (() => Promise<unknown>) | null;
  /** The field's latest e-stop, as the backend tracks it (sent → acknowledged). */
  estop: Estop | null;
  latched: boolean;
}

/** "sent to 4, acknowledged by 3" — or "confirmed in 12 ms" once everyone answered. */
export function estopProgress(estop: Estop): string {
  const total = estop.participants.length;
  if (total === 0) return "sent to no participant: none is known";
  if (estop.confirmed && estop.confirmed_at !== null) {
    return `confirmed by all ${total} in ${Math.round((estop.confirmed_at - estop.at) * 1000)} ms`;
  }
  const acked = estop.participants.filter((p) => p.acked_at !== null && p.refused === null);
  return `sent to ${total}, acknowledged by ${acked.length}`;
}

/**
 * One click, no confirmation: the field stops, for every logged-in role (a viewer at the
 * console too). Repeated clicks resend. The button says when the e-stop is latched, and under
 * it what became of the last one: sent, acknowledged by whom, or an alarm naming who has not
 * answered (the backend re-sends until they do). Logged out, the button stays where it always
 * is, marked as needing a login: an unauthenticated e-stop would let anyone on the network
 * stop the field, so the backend refuses it, and the page says so instead of pretending.
 */
export function EstopButton({ onEstop, estop, latched }: Props) {
  const [failure, setFailure] = useState<Status | null>(null);
  const [sending, setSending] = useState(false);
  const loggedOut = onEstop === null;

  async function click() {
    if (onEstop === null) {
      setFailure({ ok: false, text: "NOT SENT: log in first" });
      document.querySelector<HTMLInputElement>("input[name=username]")?.focus();
      return;
    }
    setSending(true);
    setFailure(null);
    try {
      await onEstop();
    } catch (e) {
      setFailure({ ok: false, text: `FAILED: ${errorText(e)}` });
    } finally {
      setSending(false);
    }
  }

  const shown = estop?.active ? estop : null;
  return (
    <div className="estop-wrap">
      <button
        type="button"
        className={`estop${loggedOut ? " estop-locked" : ""}${latched ? " estop-latched" : ""}`}
        data-testid="estop"
        data-armed={loggedOut ? "false" : "true"}
        data-latched={latched ? "true" : "false"}
        title={loggedOut ? "The emergency stop needs a login (any role)" : undefined}
        onClick={click}
      >
        EMERGENCY STOP
        {loggedOut && <span className="estop-note">needs login</span>}
        {latched && !loggedOut && <span className="estop-note">latched</span>}
      </button>
      {failure && (
        <span className="estop-status error" role="alert">
          {failure.text}
        </span>
      )}
      {!failure && sending && (
        <span className="estop-status" role="status">
          sending…
        </span>
      )}
      {!failure && !sending && shown && (
        <span
          className={shown.alarm ? "estop-status error" : "estop-status"}
          role={shown.alarm ? "alert" : "status"}
          data-testid="estop-progress"
          data-confirmed={shown.confirmed ? "true" : "false"}
          title={shown.alarm ?? undefined}
        >
          {shown.alarm ? `NOT CONFIRMED: ${shown.alarm}` : estopProgress(shown)}
        </span>
      )}
    </div>
  );
}
