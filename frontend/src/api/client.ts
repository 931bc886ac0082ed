/**
 * Typed HTTP client for the Troublemaker API. Every HTTP call of the app goes through here.
 *
 * Paths, parameters and bodies are checked against the backend's OpenAPI schema through
 * openapi-fetch and the generated `schema.gen.ts`. URLs are relative to the page's origin, so
 * the same build works behind the backend and behind the Vite dev proxy. A 401 on any
 * authenticated call clears the session (the app then shows the login form); every other
 * non-2xx response becomes an {@link ApiError} whose `detail` is the backend's explanation,
 * meant to be shown to the operator as is.
 */
import createClient, { type Client } from "openapi-fetch";
import type { components, paths } from "./schema.gen";
import type {
  AuditEntry,
  Campaign,
  CampaignCancelled,
  CampaignDetail,
  CampaignFilters,
  CreateCampaignRequest,
  CreateRunRequest,
  Dashboards,
  ErrorBody,
  Estop,
  FieldStatus,
  GoNoGo,
  LinkSummary,
  LoginRequest,
  LoginResponse,
  ParticipantStop,
  Run,
  RunDetail,
  RunFilters,
  RunTelemetry,
  RunTimeline,
  Scenario,
  ScenarioMap,
  User,
  UserRole,
  Verdict,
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
  /** Origin the relative API paths resolve against; the page's own by default. */
  origin?: string;
}

/** What an operator or instructor can ask of one run. */
export type RunAction = "start" | "stop" | "cancel";
export type TelemetryFormat = "csv" | "parquet";

/** A downloaded file, ready to be saved. */
export interface Download {
  blob: Blob;
  filename: string;
}

interface Outcome<T> {
  data?: T;
  error?: unknown;
  response: Response;
}

function filenameOf(response: Response, fallback: string): string {
  const cd = response.headers.get("Content-Disposition") ?? "";
  const m = /filename="?([^";]+)"?/i.exec(cd);
  return m?.[1] ?? fallback;
}

export class ApiClient {
  private readonly opts: ClientOptions;
  private readonly http: Client<paths>;
  private readonly origin: string;

  constructor(opts: ClientOptions) {
    this.opts = opts;
    this.origin = opts.origin ?? globalThis.location?.origin ?? "";
    this.http = createClient<paths>({
      baseUrl: this.origin,
      // Looked up per call, so a fetch replaced after construction (tests) is the one used.
      fetch: (req: Request) => (this.opts.fetch ?? globalThis.fetch)(req),
    });
    this.http.use({
      onRequest: ({ request }) => {
        const token = this.opts.getToken();
        if (token) request.headers.set("Authorization", `Bearer ${token}`);
        request.headers.set("Accept", "application/json");
        return request;
      },
    });
  }

  /** Awaits an openapi-fetch call and turns its outcome into data or an {@link ApiError}. */
  private async call<T>(pending: Promise<Outcome<T>>, authenticated = true): Promise<T> {
    let outcome: Outcome<T>;
    try {
      outcome = await pending;
    } catch {
      throw new ApiError(0, "backend unreachable");
    }
    const { data, error, response } = outcome;
    if (!response.ok) {
      if (response.status === 401 && authenticated) this.opts.onUnauthorized();
      throw new ApiError(response.status, describeErrorBody(error, response.status));
    }
    return data as T;
  }

  /**
   * For a response whose type in types.ts is narrower than openapi-fetch's: it widens [x, y]
   * tuples to number[], and the run's result is a free object in the schema until the backend
   * types it (`WithResult` in types.ts). The types keep the schema's field names.
   */
  private refined<R>(pending: Promise<Outcome<unknown>>): Promise<R> {
    return this.call(pending) as Promise<R>;
  }

  /** Awaits a file download and names it after the backend's Content-Disposition. */
  private async file(pending: Promise<Outcome<unknown>>, fallback: string): Promise<Download> {
    let response: Response | undefined;
    const blob = await this.call<Blob>(
      pending.then((o) => {
        response = o.response;
        return o as Outcome<Blob>;
      }),
    );
    return { blob, filename: response ? filenameOf(response, fallback) : fallback };
  }

  login(req: LoginRequest): Promise<LoginResponse> {
    return this.call(this.http.POST("/api/auth/login", { body: req }), false);
  }

  scenarios(): Promise<Scenario[]> {
    return this.call(this.http.GET("/api/scenarios"));
  }

  scenarioMap(key: string): Promise<ScenarioMap> {
    return this.refined(this.http.GET("/api/scenarios/{key}/map", { params: { path: { key } } }));
  }

  createRun(req: CreateRunRequest): Promise<Run> {
    return this.refined(this.http.POST("/api/runs", { body: req }));
  }

  runs(filters: RunFilters = {}): Promise<Run[]> {
    return this.refined(
      this.http.GET("/api/runs", { params: { query: { limit: 50, ...filters } } }),
    );
  }

  run(id: number): Promise<RunDetail> {
    return this.refined(this.http.GET("/api/runs/{run_id}", { params: { path: { run_id: id } } }));
  }

  /** What the bridge measured of each participant's link during the run. */
  async links(id: number): Promise<LinkSummary[]> {
    const reply = await this.call(
      this.http.GET("/api/runs/{run_id}/links", { params: { path: { run_id: id } } }),
    );
    return reply.links;
  }

  /** The run's timeline (armed, start, strategy switches, δ, e-stops, end) for the replay. */
  timeline(id: number): Promise<RunTimeline> {
    return this.call(
      this.http.GET("/api/runs/{run_id}/events", { params: { path: { run_id: id } } }),
    );
  }

  /** Refined: openapi-fetch widens the planner's [x, y] points to number[]. */
  telemetry(id: number): Promise<RunTelemetry> {
    return this.refined(
      this.http.GET("/api/runs/{run_id}/telemetry", { params: { path: { run_id: id } } }),
    );
  }

  /** The run's telemetry as a file (the bearer token is needed, so not a bare link). */
  downloadTelemetry(id: number, fmt: TelemetryFormat): Promise<Download> {
    return this.file(
      this.http.GET("/api/runs/{run_id}/telemetry.{fmt}", {
        params: { path: { run_id: id, fmt } },
        parseAs: "blob",
      }),
      `run-${id}-telemetry.${fmt}`,
    );
  }

  /** The run's Rerun recording. */
  downloadRecording(id: number): Promise<Download> {
    return this.file(
      this.http.GET("/api/runs/{run_id}/recording.rrd", {
        params: { path: { run_id: id } },
        parseAs: "blob",
      }),
      `run-${id}.rrd`,
    );
  }

  /** The ended run as OpenSCENARIO with its OpenDRIVE map and an index, zipped. */
  downloadOpenScenario(id: number): Promise<Download> {
    return this.file(
      this.http.GET("/api/runs/{run_id}/openscenario.zip", {
        params: { path: { run_id: id } },
        parseAs: "blob",
      }),
      `run-${id}-openscenario.zip`,
    );
  }

  /** The run as MCAP in Foxglove's schemas (Foxglove, Lichtblick). */
  downloadMcap(id: number): Promise<Download> {
    return this.file(
      this.http.GET("/api/runs/{run_id}/recording.mcap", {
        params: { path: { run_id: id } },
        parseAs: "blob",
      }),
      `run-${id}.mcap`,
    );
  }

  /** Where the viser and Rerun viewers are (null where one is not running). */
  dashboards(): Promise<Dashboards> {
    return this.call(this.http.GET("/api/dashboards"));
  }

  /** Draws the campaign's concrete scenarios and queues one run per draw (operator). */
  createCampaign(req: CreateCampaignRequest): Promise<CampaignDetail> {
    // The generated type makes every defaulted field required; the backend fills them in.
    const body = req as components["schemas"]["CampaignCreate"];
    return this.call(this.http.POST("/api/campaigns", { body }));
  }

  campaigns(filters: CampaignFilters = {}): Promise<Campaign[]> {
    return this.call(
      this.http.GET("/api/campaigns", { params: { query: { limit: 50, ...filters } } }),
    );
  }

  /** The spec, every run, and the Table II summary over the completed runs. */
  campaign(id: number): Promise<CampaignDetail> {
    return this.call(
      this.http.GET("/api/campaigns/{campaign_id}", { params: { path: { campaign_id: id } } }),
    );
  }

  /** Cancels the campaign's queued and armed runs (operator). */
  cancelCampaign(id: number): Promise<CampaignCancelled> {
    return this.call(
      this.http.POST("/api/campaigns/{campaign_id}/cancel", {
        params: { path: { campaign_id: id } },
      }),
    );
  }

  /** Holds a simulated campaign: no draw begins until it is resumed (operator). */
  pauseCampaign(id: number): Promise<Campaign> {
    return this.call(
      this.http.POST("/api/campaigns/{campaign_id}/pause", {
        params: { path: { campaign_id: id } },
      }),
    );
  }

  /** Runs a paused simulated campaign on (operator). */
  resumeCampaign(id: number): Promise<Campaign> {
    return this.call(
      this.http.POST("/api/campaigns/{campaign_id}/resume", {
        params: { path: { campaign_id: id } },
      }),
    );
  }

  /** The campaign's self-contained HTML report (409 until a run has completed). */
  campaignReport(id: number): Promise<Download> {
    return this.file(
      this.http.GET("/api/campaigns/{campaign_id}/report.html", {
        params: { path: { campaign_id: id } },
        parseAs: "blob",
      }),
      `campaign-${id}.html`,
    );
  }

  /** Every executed run of the campaign as OpenSCENARIO, its maps and an index, zipped. */
  campaignOpenScenario(id: number): Promise<Download> {
    return this.file(
      this.http.GET("/api/campaigns/{campaign_id}/openscenario.zip", {
        params: { path: { campaign_id: id } },
        parseAs: "blob",
      }),
      `campaign-${id}-openscenario.zip`,
    );
  }

  queue(): Promise<Run[]> {
    return this.refined(this.http.GET("/api/queue"));
  }

  /** New order of every queued run (409 with the reason when the queue changed meanwhile). */
  reorderQueue(runIds: number[]): Promise<Run[]> {
    return this.refined(this.http.POST("/api/queue/order", { body: { run_ids: runIds } }));
  }

  runAction(id: number, action: RunAction): Promise<Run> {
    const opts = { params: { path: { run_id: id } } };
    switch (action) {
      case "start":
        return this.refined(this.http.POST("/api/runs/{run_id}/start", opts));
      case "stop":
        return this.refined(this.http.POST("/api/runs/{run_id}/stop", opts));
      case "cancel":
        return this.refined(this.http.POST("/api/runs/{run_id}/cancel", opts));
    }
  }

  field(): Promise<FieldStatus> {
    return this.call(this.http.GET("/api/field"));
  }

  /** Every logged-in role may e-stop; the reply says whom it was sent to (acks follow). */
  estop(): Promise<Estop> {
    return this.call(this.http.POST("/api/field/estop"));
  }

  /** Clears a latched emergency stop (instructor); the field stays on hold until `confirmGo`. */
  resetField(): Promise<FieldStatus> {
    return this.call(this.http.POST("/api/field/reset"));
  }

  /**
   * The instructor confirms the go/no-go they saw (its run and generation); a 409 says it has
   * changed since, or is a no-go.
   */
  confirmGoNoGo(runId: number, generation: number): Promise<GoNoGo> {
    return this.call(
      this.http.POST("/api/field/gonogo/{run_id}/confirm", {
        params: { path: { run_id: runId } },
        body: { generation },
      }),
    );
  }

  /** Controlled stop of one participant (operator); its running run, if any, is aborted. */
  stopParticipant(participant: string): Promise<ParticipantStop> {
    return this.call(
      this.http.POST("/api/field/participants/{participant}/stop", {
        params: { path: { participant } },
      }),
    );
  }

  /** An operator's verdict and comment on a run that has ended (either may be cleared). */
  setVerdict(runId: number, verdict: Verdict | null, comment: string | null): Promise<Run> {
    return this.refined(
      this.http.PUT("/api/runs/{run_id}/verdict", {
        params: { path: { run_id: runId } },
        body: { verdict, comment },
      }),
    );
  }

  /** The instructor's go after an e-stop or a restart: the field may arm again. */
  confirmGo(): Promise<FieldStatus> {
    return this.call(this.http.POST("/api/field/confirm"));
  }

  audit(query: { limit?: number; actor?: string } = {}): Promise<AuditEntry[]> {
    return this.call(this.http.GET("/api/audit", { params: { query } }));
  }

  /** Every account (admin). */
  users(): Promise<User[]> {
    return this.call(this.http.GET("/api/users"));
  }

  /** Creates an account (admin); 409 when the name is taken, 422 for a short password. */
  createUser(username: string, password: string, role: UserRole): Promise<User> {
    return this.call(
      this.http.POST("/api/users/{username}", {
        params: { path: { username } },
        body: { password, role },
      }),
    );
  }

  /** Changes an account's role (admin); its sessions end. */
  setUserRole(username: string, role: UserRole): Promise<User> {
    return this.call(
      this.http.PUT("/api/users/{username}/role", {
        params: { path: { username } },
        body: { role },
      }),
    );
  }

  /** Sets an account's password (admin); its sessions end. */
  setUserPassword(username: string, password: string): Promise<User> {
    return this.call(
      this.http.PUT("/api/users/{username}/password", {
        params: { path: { username } },
        body: { password },
      }),
    );
  }

  /** Disables or enables an account (admin); disabling ends its sessions. */
  setUserActive(username: string, active: boolean): Promise<User> {
    const opts = { params: { path: { username } } };
    return active
      ? this.call(this.http.POST("/api/users/{username}/enable", opts))
      : this.call(this.http.POST("/api/users/{username}/disable", opts));
  }
}

/** The text to show an operator for a failed call. */
export function errorText(e: unknown): string {
  if (e instanceof ApiError) return e.detail;
  return e instanceof Error ? e.message : String(e);
}

/** Hands a downloaded file to the browser as a save. */
export function saveDownload({ blob, filename }: Download): void {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename;
  document.body.appendChild(a);
  a.click();
  a.remove();
  // Revoked later: some browsers start reading the URL only after click() returns.
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}
