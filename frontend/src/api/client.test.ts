// @vitest-environment node
import { describe, expect, it, vi } from "vitest";
import { ApiClient, ApiError, describeErrorBody } from "./client";

function jsonResponse(status: number, body: unknown): Response {
  return new Response(JSON.stringify(body), {
    status,
    headers: { "Content-Type": "application/json" },
  });
}

function client(token: string | null, respond: (url: string, init: RequestInit) => Response) {
  const fetchMock = vi.fn(async (url: string | URL | Request, init?: RequestInit) =>
    respond(String(url), init ?? {}),
  );
  const onUnauthorized = vi.fn();
  const api = new ApiClient({
    getToken: () => token,
    onUnauthorized,
    fetch: fetchMock as unknown as typeof fetch,
  });
  return { api, fetchMock, onUnauthorized };
}

describe("ApiClient", () => {
  it("sends the bearer token and a JSON body on writes", async () => {
    const { api, fetchMock } = client("tok", () => jsonResponse(201, { id: 7 }));
    await api.createRun({ scenario_key: "left-turn", method: "baseline", params: { v: 3 } });
    const [url, init] = fetchMock.mock.calls[0] ?? [];
    expect(url).toBe("/api/runs");
    expect(init?.method).toBe("POST");
    expect((init?.headers as Record<string, string> | undefined)?.Authorization).toBe("Bearer tok");
    expect(JSON.parse(String(init?.body))).toEqual({
      scenario_key: "left-turn",
      method: "baseline",
      params: { v: 3 },
    });
  });

  it("uses relative URLs for the action endpoints", async () => {
    const { api, fetchMock } = client("tok", () => jsonResponse(200, {}));
    await api.runAction(3, "cancel");
    await api.runs(50);
    await api.scenarioMap("left-turn");
    expect(fetchMock.mock.calls.map((c) => c[0])).toEqual([
      "/api/runs/3/cancel",
      "/api/runs?limit=50",
      "/api/scenarios/left-turn/map",
    ]);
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
    });
    await expect(api.field()).rejects.toMatchObject({ status: 0, detail: "backend unreachable" });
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
