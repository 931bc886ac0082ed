// @vitest-environment node
import { describe, expect, it, vi } from "vitest";
import { ApiClient, ApiError, describeErrorBody } from "./client";

function jsonResponse(status: number, body: unknown, headers: Record<string, string> = {}) {
  return new Response(JSON.stringify(body), {
    status,
    headers: { "Content-Type": "application/json", ...headers },
  });
}

interface Sent {
  path: string;
  method: string;
  headers: Headers;
  body: string;
}

const ORIGIN = "http://cc.test";

function client(token: string | null, respond: (sent: Sent) => Response) {
  const sent: Sent[] = [];
  const fetchMock = vi.fn(async (input: string | URL | Request, init?: RequestInit) => {
    const req = input instanceof Request ? input : new Request(String(input), init);
    const url = new URL(req.url);
    const s = {
      path: url.pathname + url.search,
      method: req.method,
      headers: req.headers,
      body: await req.text(),
    };
    sent.push(s);
    return respond(s);
  });
  const onUnauthorized = vi.fn();
  const api = new ApiClient({
    getToken: () => token,
    onUnauthorized,
    fetch: fetchMock as unknown as typeof fetch,
    origin: ORIGIN,
  });
  return { api, sent, onUnauthorized };
}

describe("ApiClient", () => {
  it("sends the bearer token and a JSON body on writes", async () => {
    const { api, sent } = client("tok", () => jsonResponse(201, { id: 7 }));
    await api.createRun({ scenario_key: "left-turn", method: "baseline", params: { v: 3 } });
    const [s] = sent;
    expect(s?.path).toBe("/api/runs");
    expect(s?.method).toBe("POST");
    expect(s?.headers.get("Authorization")).toBe("Bearer tok");
    expect(s?.headers.get("Content-Type")).toBe("application/json");
    expect(JSON.parse(s?.body ?? "")).toEqual({
      scenario_key: "left-turn",
      method: "baseline",
      params: { v: 3 },
    });
  });

  it("addresses the endpoints as the schema names them", async () => {
    const { api, sent } = client("tok", () => jsonResponse(200, {}));
    await api.runAction(3, "cancel");
    await api.runAction(3, "stop");
    await api.runs({ limit: 20, state: "aborted", method: "baseline" });
    await api.scenarioMap("left-turn");
    await api.reorderQueue([4, 2]);
    await api.audit({ limit: 100, actor: "op" });
    await api.resetField();
    await api.confirmGo();
    await api.estop();
    await api.telemetry(9);
    expect(sent.map((s) => `${s.method} ${s.path}`)).toEqual([
      "POST /api/runs/3/cancel",
      "POST /api/runs/3/stop",
      "GET /api/runs?limit=20&state=aborted&method=baseline",
      "GET /api/scenarios/left-turn/map",
      "POST /api/queue/order",
      "GET /api/audit?limit=100&actor=op",
      "POST /api/field/reset",
      "POST /api/field/confirm",
      "POST /api/field/estop",
      "GET /api/runs/9/telemetry",
    ]);
    expect(JSON.parse(sent[4]?.body ?? "")).toEqual({ run_ids: [4, 2] });
  });

  it("reports a 401 on an authenticated call and throws", async () => {
    const { api, onUnauthorized } = client("old", () =>
      jsonResponse(401, { detail: "token expired" }),
    );
    await expect(api.queue()).rejects.toMatchObject({ status: 401, detail: "token expired" });
    expect(onUnauthorized).toHaveBeenCalledTimes(1);
  });

  it("does not treat bad credentials at login as a lost session", async () => {
    const { api, onUnauthorized } = client(null, () =>
      jsonResponse(401, { detail: "wrong username or password" }),
    );
    await expect(api.login({ username: "a", password: "b" })).rejects.toBeInstanceOf(ApiError);
    expect(onUnauthorized).not.toHaveBeenCalled();
  });

  it("carries the backend's reason for a 409", async () => {
    const { api } = client("tok", () => jsonResponse(409, { detail: "target t1 not ready" }));
    await expect(api.runAction(1, "start")).rejects.toMatchObject({
      status: 409,
      detail: "target t1 not ready",
    });
  });

  it("turns a network failure into an ApiError", async () => {
    const api = new ApiClient({
      getToken: () => null,
      onUnauthorized: () => {},
      fetch: (() => Promise.reject(new TypeError("failed"))) as unknown as typeof fetch,
      origin: ORIGIN,
    });
    await expect(api.field()).rejects.toMatchObject({ status: 0, detail: "backend unreachable" });
  });

  it("downloads telemetry as a blob named by the backend, with the token", async () => {
    const { api, sent } = client(
      "tok",
      () =>
        new Response("participant,seq\nvut,1\n", {
          status: 200,
          headers: {
            "Content-Type": "text/csv",
            "Content-Disposition": 'attachment; filename="run-5-telemetry.csv"',
          },
        }),
    );
    const file = await api.downloadTelemetry(5, "csv");
    expect(sent[0]?.path).toBe("/api/runs/5/telemetry.csv");
    expect(sent[0]?.headers.get("Authorization")).toBe("Bearer tok");
    expect(file.filename).toBe("run-5-telemetry.csv");
    expect(await file.blob.text()).toBe("participant,seq\nvut,1\n");
  });
});

describe("describeErrorBody", () => {
  it("joins FastAPI validation errors", () => {
    const body = {
      detail: [
        { loc: ["body", "params", "speed"], msg: "too large", type: "x" },
        { msg: "bad method" },
      ],
    };
    expect(describeErrorBody(body, 422)).toBe("params.speed: too large; bad method");
  });

  it("falls back to the status", () => {
    expect(describeErrorBody(null, 502)).toBe("request failed (HTTP 502)");
  });
});
