import type { Session } from "../api/session";
import type { FieldStatus } from "../api/types";
import type { LinkStatus } from "../lib/staleness";
import type { Received } from "../live/store";
import { EstopButton } from "./EstopButton";

/** Field status older than this is no longer shown as the current state. */
const FIELD_OLD_AFTER_S = 3;

interface Props {
  session: Session | null;
  field: Received<FieldStatus> | null;
  link: LinkStatus | null;
  now: number;
  onLogout: () => void;
  onEstop: () => Promise<unknown>;
}

export function Header({ session, field, link, now, onLogout, onEstop }: Props) {
  const old = field !== null && now - field.receivedAt > FIELD_OLD_AFTER_S;
  const state = field?.value.state ?? "unknown";
  return (
    <header className="app-header">
      <h1>Troublemaker</h1>
      <div className="field-state">
        <span
          className={`badge state-${state}${old ? " old" : ""}`}
          data-testid="field-state"
          data-state={state}
          title={old ? "field status not updated recently" : undefined}
        >
          {state}
          {old ? " (old)" : ""}
        </span>
        {field?.value.reason && (
          <span className="field-reason" data-testid="field-reason">
            {field.value.reason}
          </span>
        )}
      </div>
      {link && (
        <span className={`link link-${link}`} data-testid="link-status" data-state={link}>
          {link}
        </span>
      )}
      <div className="spacer" />
      <div className="login-status" data-testid="login-status">
        {session ? (
          <>
            {session.username}
            {session.role ? ` (${session.role})` : ""}{" "}
            <button type="button" className="link-button" onClick={onLogout}>
              log out
            </button>
          </>
        ) : (
          "not logged in"
        )}
      </div>
      <EstopButton onEstop={onEstop} />
    </header>
  );
}
