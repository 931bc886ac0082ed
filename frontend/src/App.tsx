import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import { ApiClient } from "./api/client";
import {
  clearSession,
  loadSession,
  type Session,
  saveSession,
  sessionFromLogin,
} from "./api/session";
import type { Dashboards } from "./api/types";
import { Header } from "./components/Header";
import { LoginForm } from "./components/LoginForm";
import { Shell } from "./components/Shell";
import { useTicker } from "./lib/hooks";
import { useRoute } from "./lib/route";
import { PaintLagProbe } from "./live/paintLag";
import { LiveStore } from "./live/store";

/** How often the tables and indicators re-read the live store. */
const UI_TICK_MS = 250;
/** The viewers' addresses can change when their processes restart. */
const DASHBOARDS_POLL_MS = 60_000;

/** Where the viewers are, while logged in. */
function useDashboards(api: ApiClient, session: Session | null): Dashboards | null {
  const [dashboards, setDashboards] = useState<Dashboards | null>(null);
  const loggedIn = session !== null;
  useEffect(() => {
    if (!loggedIn) return;
    let alive = true;
    const load = () =>
      api.dashboards().then(
        (d) => alive && setDashboards(d),
        () => alive && setDashboards(null),
      );
    void load();
    const timer = setInterval(load, DASHBOARDS_POLL_MS);
    return () => {
      alive = false;
      clearInterval(timer);
    };
  }, [api, loggedIn]);
  return dashboards;
}

export function App() {
  const [session, setSession] = useState<Session | null>(() => loadSession());
  const [notice, setNotice] = useState<string | null>(null);
  const sessionRef = useRef(session);
  sessionRef.current = session;

  const store = useMemo(() => new LiveStore(), []);
  const probe = useMemo(() => new PaintLagProbe(), []);
  useEffect(() => {
    window.__tmPaintLag = probe;
    return () => {
      delete window.__tmPaintLag;
    };
  }, [probe]);

  const endSession = useCallback(
    (why: string | null) => {
      clearSession();
      sessionRef.current = null;
      setSession(null);
      setNotice(why);
      store.reset();
    },
    [store],
  );
  const onAuthFailure = useCallback(() => {
    // Late 401s from requests sent before a logout must not raise a second notice.
    if (sessionRef.current === null) return;
    endSession("Your session has expired or was refused. Please log in again.");
  }, [endSession]);

  const api = useMemo(
    () =>
      new ApiClient({
        getToken: () => sessionRef.current?.token ?? null,
        onUnauthorized: onAuthFailure,
      }),
    [onAuthFailure],
  );

  const login = useCallback(
    async (username: string, password: string) => {
      const s = sessionFromLogin(await api.login({ username, password }));
      saveSession(s);
      sessionRef.current = s;
      setNotice(null);
      setSession(s);
    },
    [api],
  );

  const route = useRoute();
  const dashboards = useDashboards(api, session);
  useTicker(UI_TICK_MS);
  const now = store.now();

  return (
    <div className="app">
      <Header
        session={session}
        field={session ? store.field : null}
        link={session ? store.link() : null}
        now={now}
        route={route}
        dashboards={dashboards}
        onLogout={() => endSession(null)}
        onEstop={session ? () => api.estop() : null}
      />
      {session ? (
        <Shell
          api={api}
          store={store}
          probe={probe}
          session={session}
          route={route}
          now={now}
          onAuthFailure={onAuthFailure}
        />
      ) : (
        <main className="login-page">
          {notice && (
            <p className="notice" role="status">
              {notice}
            </p>
          )}
          <LoginForm onLogin={login} />
        </main>
      )}
    </div>
  );
}
