import { useCallback, useMemo, useRef, useState } from "react";
import { ApiClient } from "./api/client";
import {
  clearSession,
  loadSession,
  type Session,
  saveSession,
  sessionFromLogin,
} from "./api/session";
import { Dashboard } from "./components/Dashboard";
import { Header } from "./components/Header";
import { LoginForm } from "./components/LoginForm";
import { useTicker } from "./lib/hooks";
import { LiveStore } from "./live/store";

/** How often the tables and indicators re-read the live store. */
const UI_TICK_MS = 250;

export function App() {
  const [session, setSession] = useState<Session | null>(() => loadSession());
  const [notice, setNotice] = useState<string | null>(null);
  const sessionRef = useRef(session);
  sessionRef.current = session;

  const store = useMemo(() => new LiveStore(), []);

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

  useTicker(UI_TICK_MS);
  const now = store.now();

  return (
    <div className="app">
      <Header
        session={session}
        field={session ? store.field : null}
        link={session ? store.link() : null}
        now={now}
        onLogout={() => endSession(null)}
        onEstop={() => api.estop()}
      />
      {session ? (
        <Dashboard
          api={api}
          store={store}
          token={session.token}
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
