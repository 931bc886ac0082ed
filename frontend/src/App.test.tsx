import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { useEffect } from "react";
import { afterEach, describe, expect, it, vi } from "vitest";
import { App } from "./App";
import type { ApiClient } from "./api/client";

// The dashboard's canvas and chart need a real browser; here it only has to make one
// authenticated call so the test can watch what a 401 does to the session.
vi.mock("./components/Dashboard", () => ({
  Dashboard: ({ api }: { api: ApiClient }) => {
    useEffect(() => {
      api.queue().catch(() => {});
    }, [api]);
    return <div data-testid="dashboard" />;
  },
}));

function stubFetch(handler: (url: string, init: RequestInit) => Response) {
  const mock = vi.fn(async (url: string | URL | Request, init?: RequestInit) =>
    handler(String(url), init ?? {}),
  );
  vi.stubGlobal("fetch", mock);
  return mock;
}

const json = (status: number, body: unknown) =>
  new Response(JSON.stringify(body), { status, headers: { "Content-Type": "application/json" } });

afterEach(() => {
  vi.unstubAllGlobals();
});

describe("App", () => {
  it("logs in, keeps the token for the tab and sends it on calls", async () => {
    const fetchMock = stubFetch((url) =>
      url === "/api/auth/login"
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
    await waitFor(() => expect(fetchMock).toHaveBeenCalledTimes(2));
    const [, init] = fetchMock.mock.calls[1] ?? [];
    expect((init?.headers as Record<string, string> | undefined)?.Authorization).toBe(
      "Bearer tok1",
    );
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

  it("shows why a login failed", async () => {
    stubFetch(() => json(401, { detail: "wrong username or password" }));
    render(<App />);
    fireEvent.change(screen.getByLabelText("Username"), { target: { value: "op" } });
    fireEvent.change(screen.getByLabelText("Password"), { target: { value: "bad" } });
    fireEvent.click(screen.getByTestId("login-submit"));
    expect((await screen.findByRole("alert")).textContent).toBe("wrong username or password");
  });
});
