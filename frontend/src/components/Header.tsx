import type { Session } from "../api/session";
import type { Dashboards, FieldStatus, UserRole } from "../api/types";
import { hasRole } from "../lib/roles";
import { hrefOf, type Route } from "../lib/route";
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
  route: Route;
  dashboards: Dashboards | null;
  onLogout: () => void;
  onEstop: (() => Promise<unknown>) | null;
}

const VIEWS: Array<{ route: Route; label: string; needs?: UserRole }> = [
  { route: { view: "live" }, label: "Live" },
  { route: { view: "history" }, label: "History" },
  { route: { view: "campaigns" }, label: "Campaigns" },
  { route: { view: "audit" }, label: "Audit" },
  { route: { view: "users" }, label: "Users", needs: "admin" },
];

function ViewerLinks({ dashboards }: Pick<Props, "dashboards">) {
  const link = (url: string | null | undefined, label: string) =>
    url ? (
      <a href={url} target="_blank" rel="noreferrer">
        {label} ↗
      </a>
    ) : (
      <span className="muted" title={`${label} is not running`}>
        {label} off
      </span>
    );
  return (
    <span className="viewer-links" data-testid="viewer-links">
      {link(dashboards?.viser_url, "viser")} {link(dashboards?.rerun_url, "Rerun")}
    </span>
  );
}

export function Header({ session, field, link, now, route, dashboards, onLogout, onEstop }: Props) {
  const old = field !== null && now - field.receivedAt > FIELD_OLD_AFTER_S;
  const state = field?.value.state ?? "unknown";
  const current =
    route.view === "run" ? "history" : route.view === "campaign" ? "campaigns" : route.view;
  return (
    <header className="app-header">
      <h1>Troublemaker</h1>
      <div className="field-state">
        <span
          className={`badge state-${state}${old ? " old" : ""}`}
          data-testid="field-state"
          data-state={state}
          // The reason is in the field panel and here on hover: in the header it made the
          // line wrap (a latched e-stop's reason is long).
          title={
            [field?.value.reason, old ? "field status not updated recently" : null]
              .filter(Boolean)
              .join("; ") || undefined
          }
        >
          {state}
          {old ? " (old)" : ""}
        </span>
      </div>
      {link && (
        <span className={`link link-${link}`} data-testid="link-status" data-state={link}>
          {link}
        </span>
      )}
      {session && (
        <nav className="views" aria-label="Views">
          {VIEWS.filter((v) => !v.needs || hasRole(session.role, v.needs)).map((v) => (
            <a
              key={v.route.view}
              href={hrefOf(v.route)}
              data-testid={`nav-${v.route.view}`}
              aria-current={current === v.route.view ? "page" : undefined}
            >
              {v.label}
            </a>
          ))}
        </nav>
      )}
      {session && <ViewerLinks dashboards={dashboards} />}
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
      <EstopButton
        onEstop={onEstop}
        estop={field?.value.estop ?? null}
        latched={field?.value.estop_latched ?? false}
      />
    </header>
  );
}
