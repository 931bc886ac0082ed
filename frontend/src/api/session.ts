/**
 * The logged-in session, kept in sessionStorage: it survives a reload of the tab but not
 * closing it, and is not shared between tabs.
 */
import type { LoginResponse } from "./types";

const KEY = "troublemaker.session";

export interface Session {
  token: string;
  username: string;
  role: string;
}

export function sessionFromLogin(res: LoginResponse): Session {
  return { token: res.access_token, username: res.username, role: res.role };
}

export function loadSession(storage: Storage = sessionStorage): Session | null {
  const raw = storage.getItem(KEY);
  if (!raw) return null;
  try {
    const s = JSON.parse(raw) as Partial<Session>;
    if (typeof s.token === "string" && s.token && typeof s.username === "string") {
      return { token: s.token, username: s.username, role: String(s.role ?? "") };
    }
  } catch {
    // A corrupt entry is treated as logged out and overwritten at the next login.
  }
  return null;
}

export function saveSession(session: Session, storage: Storage = sessionStorage): void {
  storage.setItem(KEY, JSON.stringify(session));
}

export function clearSession(storage: Storage = sessionStorage): void {
  storage.removeItem(KEY);
}
