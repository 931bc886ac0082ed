import { type FormEvent, useCallback, useState } from "react";
import { type ApiClient, errorText } from "../api/client";
import type { Session } from "../api/session";
import { USER_ROLES, type User, type UserRole } from "../api/types";
import { formatDate } from "../lib/format";
import { usePolling } from "../lib/hooks";
import { hasRole } from "../lib/roles";

interface Props {
  api: ApiClient;
  session: Session;
}

const POLL_MS = 10_000;
/** As the backend checks it (backend/auth/passwords.py); the backend's answer is the rule. */
const MIN_PASSWORD = 8;

function when(unixS: number): string {
  return formatDate(unixS);
}

interface RowActions {
  setRole: (role: UserRole) => Promise<boolean>;
  setActive: (active: boolean) => Promise<boolean>;
  setPassword: (password: string) => Promise<boolean>;
}

/** One account's row: its role, a new password, disable/enable. Each change ends its sessions. */
function UserRow({ user, self, actions }: { user: User; self: boolean; actions: RowActions }) {
  const [password, setPassword] = useState("");
  const name = user.username;
  const submitPassword = async (e: FormEvent) => {
    e.preventDefault();
    if (await actions.setPassword(password)) setPassword("");
  };
  return (
    <tr data-testid={`user-${name}`} className={user.active ? undefined : "refused"}>
      <td>
        {name}
        {self ? " (you)" : ""}
      </td>
      <td>
        <select
          aria-label={`role of ${name}`}
          data-testid={`user-role-${name}`}
          value={user.role}
          onChange={(e) => void actions.setRole(e.target.value as UserRole)}
        >
          {USER_ROLES.map((r) => (
            <option key={r} value={r}>
              {r}
            </option>
          ))}
        </select>
      </td>
      <td className={user.active ? "ok" : "bad"}>{user.active ? "active" : "disabled"}</td>
      <td className="time">{when(user.created_at)}</td>
      <td>
        <form className="buttons" onSubmit={submitPassword}>
          <input
            type="password"
            autoComplete="new-password"
            aria-label={`new password for ${name}`}
            data-testid={`user-password-${name}`}
            value={password}
            minLength={MIN_PASSWORD}
            placeholder="new password"
            onChange={(e) => setPassword(e.target.value)}
          />
          <button type="submit" data-testid={`user-set-password-${name}`} disabled={!password}>
            set
          </button>
        </form>
      </td>
      <td>
        <button
          type="button"
          data-testid={`user-toggle-${name}`}
          onClick={() => void actions.setActive(!user.active)}
        >
          {user.active ? "disable" : "enable"}
        </button>
      </td>
    </tr>
  );
}

/** Accounts, for admins: create, change role, set password, disable/enable (all audited). */
export function UsersView({ api, session }: Props) {
  const admin = hasRole(session.role, "admin");
  const users = usePolling(
    useCallback(() => (admin ? api.users() : Promise.resolve([])), [api, admin]),
    POLL_MS,
  );
  const { refresh } = users;
  const [notice, setNotice] = useState<string | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [name, setName] = useState("");
  const [password, setPassword] = useState("");
  const [role, setRole] = useState<UserRole>("viewer");

  /** Runs one change, says what happened (or why not), and re-reads the list. */
  const run = useCallback(
    async (done: string, change: () => Promise<unknown>): Promise<boolean> => {
      setNotice(null);
      setError(null);
      try {
        await change();
        setNotice(done);
        return true;
      } catch (e) {
        setError(errorText(e));
        return false;
      } finally {
        refresh();
      }
    },
    [refresh],
  );

  if (!admin) {
    return (
      <main className="page">
        <p className="error">Managing accounts needs the admin role (you are {session.role}).</p>
      </main>
    );
  }

  const create = async (e: FormEvent) => {
    e.preventDefault();
    const username = name.trim();
    const ok = await run(`${username} created as ${role}`, () =>
      api.createUser(username, password, role),
    );
    if (ok) {
      setName("");
      setPassword("");
    }
  };

  const actionsFor = (name: string): RowActions => ({
    setRole: (r) => run(`${name} is now ${r}`, () => api.setUserRole(name, r)),
    setActive: (a) =>
      run(`${name} ${a ? "enabled" : "disabled"}`, () => api.setUserActive(name, a)),
    setPassword: (p) => run(`new password set for ${name}`, () => api.setUserPassword(name, p)),
  });

  return (
    <main className="page">
      <section className="panel" aria-label="Accounts">
        <h2>Accounts</h2>
        <p className="muted">
          A change of role or password, and disabling, end that account's sessions at once.
        </p>
        {notice && (
          <p className="ok" role="status" data-testid="users-notice">
            {notice}
          </p>
        )}
        {error && (
          <p className="error" role="alert" data-testid="users-error">
            {error}
          </p>
        )}
        {users.error && <p className="error">Accounts not updated: {users.error}</p>}
        {!users.data ? (
          <p className="muted">Loading…</p>
        ) : (
          <table className="dense" data-testid="users">
            <thead>
              <tr>
                <th>user</th>
                <th>role</th>
                <th>state</th>
                <th>created</th>
                <th>password</th>
                <th />
              </tr>
            </thead>
            <tbody>
              {users.data.map((u) => (
                <UserRow
                  key={u.username}
                  user={u}
                  self={u.username === session.username}
                  actions={actionsFor(u.username)}
                />
              ))}
            </tbody>
          </table>
        )}
      </section>
      <section className="panel" aria-label="New account">
        <h2>New account</h2>
        <form className="filters" onSubmit={create}>
          <label>
            Username
            <input
              data-testid="new-user-name"
              value={name}
              required
              maxLength={64}
              pattern="[A-Za-z0-9_.@\-]+"
              autoComplete="off"
              onChange={(e) => setName(e.target.value)}
            />
          </label>
          <label>
            Password
            <input
              data-testid="new-user-password"
              type="password"
              autoComplete="new-password"
              value={password}
              required
              minLength={MIN_PASSWORD}
              onChange={(e) => setPassword(e.target.value)}
            />
          </label>
          <label>
            Role
            <select
              data-testid="new-user-role"
              value={role}
              onChange={(e) => setRole(e.target.value as UserRole)}
            >
              {USER_ROLES.map((r) => (
                <option key={r} value={r}>
                  {r}
                </option>
              ))}
            </select>
          </label>
          <button type="submit" data-testid="new-user-create">
            Create
          </button>
        </form>
      </section>
    </main>
  );
}
