/**
 * Typed HTTP client for the Troublemaker API. Every HTTP call of the app goes through here.
 *
 * URLs are relative (`/api/...`) so the same build works behind the backend and behind the
 * Vite dev proxy. A 401 on any authenticated call clears the session (the app then shows the
 * login form); every other non-2xx response becomes an {@link ApiError} whose `detail` is the
 * backend's explanation, meant to be shown to the operator as is.
 */
import type {
  CreateRunRequest,
  ErrorBody,
  EstopResponse,
  FieldStatus,
  LoginRequest,
  LoginResponse,
  Run,
  Scenario,
  ScenarioMap,
} from "./types";

export class ApiError extends Error {
  readonly status: number;
  readonly detail: string;

  constructor(status: number, detail: string) {
    super(`HTTP ${status}: ${detail}`);
    this.name = "ApiError";
    this.status = status;
    this.detail = detail;
  }
}

/** Turns an error body (plain string or FastAPI's validation list) into one readable line. */
export function describeErrorBody(body: unknown, status: number): string {
  const detail = (body as Partial<ErrorBody> | null)?.detail;
  if (typeof detail === "string" && detail.length > 0) return detail;
  if (Array.isArray(detail) && detail.length > 0) {
    return detail
      .map((d) => {
        const where = Array.isArray(d.loc) ? d.loc.filter((p) => p !== "body").join(".") : "";
        return where ? `${where}: ${d.msg}` : d.msg;
      })
      .join("; ");
  }
  return `request failed (HTTP ${status})`;
}

export interface ClientOptions {
  /** Current bearer token, or null when logged out. */
  getToken: () => string | null;
  /** Called once per 401 on an authenticated request. */
  onUnauthorized: () => void;
  fetch?: typeof fetch;
}

export class ApiClient {
  private readonly opts: ClientOptions;

  constructor(opts: ClientOptions) {
    this.opts = opts;
  }

  private async request<T>(method: string, path: string, body?: unknown): Promise<T> {
    const headers: Record<string, string> = { Accept: "application/json" };
    const token = this.opts.getToken();
    if (token) headers.Authorization = `Bearer ${token}`;
    if (body !== undefined) headers["Content-Type"] = "application/json";
    const doFetch = this.opts.fetch ?? fetch;
    let res: Response;
    try {
      res = await doFetch(path, {
        method,
        headers,
        body: body === undefined ? undefined : JSON.stringify(body),
      });
    } catch {
      throw new ApiError(0, "backend unreachable");
    }
    const parsed: unknown = await res.json().catch(() => null);
    if (!res.ok) {
      if (res.status === 401 && path !== "/api/auth/login") this.opts.onUnauthorized();
      throw new ApiError(res.status, describeErrorBody(parsed, res.status));
    }
    return parsed as T;
  }

  login(req: LoginRequest): Promise<LoginResponse> {
    return this.request("POST", "/api/auth/login", req);
  }

  scenarios(): Promise<Scenario[]> {
    return this.request("GET", "/api/scenarios");
  }

  scenarioMap(key: string): Promise<ScenarioMap> {
    return this.request("GET", `/api/scenarios/${encodeURIComponent(key)}/map`);
  }

  createRun(req: CreateRunRequest): Promise<Run> {
    return this.request("POST", "/api/runs", req);
  }

  runs(limit = 50): Promise<Run[]> {
    return this.request("GET", `/api/runs?limit=${limit}`);
  }

  run(id: number): Promise<Run> {
    return this.request("GET", `/api/runs/${id}`);
  }

  queue(): Promise<Run[]> {
    return this.request("GET", "/api/queue");
  }

  runAction(id: number, action: "start" | "stop" | "cancel"): Promise<Run> {
    return this.request("POST", `/api/runs/${id}/${action}`);
  }

  field(): Promise<FieldStatus> {
    return this.request("GET", "/api/field");
  }

  estop(): Promise<EstopResponse> {
    return this.request("POST", "/api/field/estop");
  }
}

/** The text to show an operator for a failed call. */
export function errorText(e: unknown): string {
  if (e instanceof ApiError) return e.detail;
  return e instanceof Error ? e.message : String(e);
}
