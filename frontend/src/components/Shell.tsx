import { useEffect } from "react";
import type { ApiClient } from "../api/client";
import { LiveConnection, liveUrl } from "../api/live";
import type { Session } from "../api/session";
import type { Route } from "../lib/route";
import type { PaintLagProbe } from "../live/paintLag";
import type { LiveStore } from "../live/store";
import { AuditView } from "../views/AuditView";
import { CampaignsView } from "../views/CampaignsView";
import { CampaignView } from "../views/CampaignView";
import { HistoryView } from "../views/HistoryView";
import { LiveView } from "../views/LiveView";
import { RunView } from "../views/RunView";
import { UsersView } from "../views/UsersView";

interface Props {
  api: ApiClient;
  store: LiveStore;
  probe: PaintLagProbe;
  session: Session;
  route: Route;
  /** Local unix seconds, advanced by the app's ticker. */
  now: number;
  onAuthFailure: () => void;
}

/** Field status is fetched over HTTP only while the stream has not delivered it lately. */
const FIELD_POLL_MS = 2000;

/**
 * The logged-in app: one live connection for the whole session (the header's state and link
 * indicators stay live in every view), and the view the URL names.
 */
export function Shell({ api, store, probe, session, route, now, onAuthFailure }: Props) {
  useEffect(() => {
    const conn = new LiveConnection({
      url: liveUrl(window.location, session.token),
      onMessage: (m) => {
        if (m.type === "state") probe.arrived(m.t);
        store.ingest(m);
      },
      onSocketState: (s) => store.setSocketState(s),
      onAuthFailure,
    });
    conn.start();
    return () => conn.stop();
  }, [store, probe, session.token, onAuthFailure]);

  useEffect(() => {
    const poll = () => {
      if (store.field && store.now() - store.field.receivedAt < FIELD_POLL_MS / 1000) return;
      api.field().then(
        (f) => store.setField(f),
        () => {}, // the header shows the status as old; the next poll retries
      );
    };
    poll();
    const id = setInterval(poll, FIELD_POLL_MS);
    return () => clearInterval(id);
  }, [api, store]);

  switch (route.view) {
    case "history":
      return <HistoryView api={api} />;
    case "run":
      return <RunView api={api} runId={route.runId} />;
    case "audit":
      return <AuditView api={api} />;
    case "users":
      return <UsersView api={api} session={session} />;
    case "campaigns":
      return <CampaignsView api={api} userRole={session.role} />;
    case "campaign":
      return <CampaignView api={api} campaignId={route.campaignId} userRole={session.role} />;
    case "live":
      return <LiveView api={api} store={store} probe={probe} userRole={session.role} now={now} />;
  }
}
