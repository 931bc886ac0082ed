import { useState } from "react";
import { errorText } from "../api/client";

interface Props {
  onEstop: () => Promise<unknown>;
}

/** One click, no confirmation: the field stops. Repeated clicks resend. */
export function EstopButton({ onEstop }: Props) {
  const [status, setStatus] = useState<{ ok: boolean; text: string } | null>(null);

  async function click() {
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
      <button type="button" className="estop" data-testid="estop" onClick={click}>
        EMERGENCY STOP
      </button>
      {status && (
        <span className={status.ok ? "estop-status" : "estop-status error"} role="status">
          {status.text}
        </span>
      )}
    </div>
  );
}
