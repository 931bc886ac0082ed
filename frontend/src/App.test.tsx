import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { useEffect } from "react";
import { afterEach, describe, expect, it, vi } from "vitest";
import { App } from "./App";
import type { ApiClient } from "./api/client";

// The logged-in views need a real browser (canvas, charts, WebSocket); here the shell only
// has to make one authenticated call so the test can watch what a 401 does to the session.
vi.mock("./components/Shell", () => ({
  Shell: ({ api }: { api: ApiClient }) => {
    useEffect(() => {
      api.queue().catch(() => {});
    }, [api]);
    return <div data-testid="dashboard" />;
  },
}));

/** Every request the app made: its path and headers. */
function stubFetch(handler: (path: string) => Response) {
  const calls: Array<{ path: string; headers: Headers }> = [];
  const mock = vi.fn(async (input: string | URL | Request, init?: RequestInit) => {
    const req =
      input instanceof Request ? input : new Request(new URL(String(input), location.href), init);
    const path = new URL(req.url).pathname;
    calls.push({ path, headers: req.headers });
    return handler(path);
  });
  vi.stubGlobal("fetch", mock);
  return calls;
}

const json = (status: number, body: unknown) =>
  new Response(JSON.stringify(body), { status, headers: { "Content-Type": "application/json" } });

afterEach(() => {
  vi.unstubAllGlobals();
});

describe("App", () => {
  it("logs in, keeps the token for the tab and sends it on calls", async () => {
    const calls = stubFetch((path) =>
      path === "/api/auth/login"
        ? json(200, {
            access_token: "tok1",
            token_type: "bearer",
            username: "op",
            role: "operator",
          })
        : json(200, []),
    );
    render(<App />);
    expect(screen.getByTestId("estop")).toBeTruthy();
    fireEvent.change(screen.getByLabelText("Username"), { target: { value: "op" } });
    fireEvent.change(screen.getByLabelText("Password"), { target: { value: "pw" } });
    fireEvent.click(screen.getByTestId("login-submit"));
    await screen.findByTestId("dashboard");
    expect(JSON.parse(sessionStorage.getItem("troublemaker.session") ?? "{}").token).toBe("tok1");
    expect(screen.getByTestId("login-status").textContent).toContain("op (operator)");
    await waitFor(() => expect(calls.some((c) => c.path === "/api/queue")).toBe(true));
    const queueCall = calls.find((c) => c.path === "/api/queue");
    expect(queueCall?.headers.get("Authorization")).toBe("Bearer tok1");
    expect(calls[0]?.headers.get("Authorization")).toBeNull();
  });

  it("returns to the login form when the backend answers 401", async () => {
    sessionStorage.setItem(
      "troublemaker.session",
      JSON.stringify({ token: "expired", username: "op", role: "operator" }),
    );
    stubFetch(() => json(401, { detail: "token expired" }));
    render(<App />);
    expect(await screen.findByText(/session has expired/)).toBeTruthy();
    expect(screen.queryByTestId("dashboard")).toBeNull();
    expect(sessionStorage.getItem("troublemaker.session")).toBeNull();
  });

  it("keeps the e-stop visible when logged out, and says it needs a login", async () => {
    const calls = stubFetch(() => json(401, { detail: "log in first" }));
    render(<App />);
    const estop = screen.getByTestId("estop");
    expect(estop.textContent).toContain("needs login");
    fireEvent.click(estop);
    expect((await screen.findByText("NOT SENT: log in first")).textContent).toBeTruthy();
    expect(calls).toEqual([]);
  });

  it("shows why a login failed", async () => {
    stubFetch(() => json(401, { detail: "wrong username or password" }));
    render(<App />);
    fireEvent.change(screen.getByLabelText("Username"), { target: { value: "op" } });
    fireEvent.change(screen.getByLabelText("Password"), { target: { value: "bad" } });
    fireEvent.click(screen.getByTestId("login-submit"));
    expect((await screen.findByRole("alert")).textContent).toBe("wrong username or password");
  });
});
