import { useState } from "react";
import { errorText } from "../api/client";
import type { Status } from "../lib/status";

interface Props {
  /** Sends the e-stop; null when logged out (the e-stop is an authenticated command). */
  onEstop: (() => Promise<unknown>) | null;
}

/**
 * One click, no confirmation: the field stops. Repeated clicks resend. Logged out, the button
 * stays where it always is, marked as needing a login: an unauthenticated e-stop would let
 * anyone on the network stop the field, so the backend refuses it, and the page says so
 * instead of pretending to send it.
 */
export function EstopButton({ onEstop }: Props) {
  const [status, setStatus] = useState<Status | null>(null);
  const loggedOut = onEstop === null;

  async function click() {
    if (onEstop === null) {
      setStatus({ ok: false, text: "NOT SENT: log in first" });
      document.querySelector<HTMLInputElement>("input[name=username]")?.focus();
      return;
    }
    setStatus({ ok: true, text: "sending…" });
    try {
      await onEstop();
      setStatus({ ok: true, text: `sent ${new Date().toLocaleTimeString()}` });
    } catch (e) {
      setStatus({ ok: false, text: `FAILED: ${errorText(e)}` });
    }
  }

  return (
    <div className="estop-wrap">
      <button
        type="button"
        className={loggedOut ? "estop estop-locked" : "estop"}
        data-testid="estop"
        data-armed={loggedOut ? "false" : "true"}
        title={loggedOut ? "The emergency stop needs a logged-in operator" : undefined}
        onClick={click}
      >
        EMERGENCY STOP
        {loggedOut && <span className="estop-note">needs login</span>}
      </button>
      {status && (
        <span className={status.ok ? "estop-status" : "estop-status error"} role="status">
          {status.text}
        </span>
      )}
    </div>
  );
}
