import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { type ApiClient, ApiError } from "../api/client";
import type { User } from "../api/types";
import { UsersView } from "./UsersView";

const ADMIN = { token: "t", username: "admin", role: "admin" };

function user(overrides: Partial<User> = {}): User {
  return {
    username: "ivy",
    role: "instructor",
    active: true,
    created_at: 1_700_000_000,
    ...overrides,
  };
}

function fakeApi(users: User[]) {
  const api = {
    users: vi.fn(async () => users),
    createUser: vi.fn(async (username: string, _p: string, role: User["role"]) =>
      user({ username, role }),
    ),
    setUserRole: vi.fn(async (username: string, role: User["role"]) => user({ username, role })),
    setUserPassword: vi.fn(async (username: string) => user({ username })),
    setUserActive: vi.fn(async (username: string, active: boolean) => user({ username, active })),
  };
  return api as unknown as ApiClient & typeof api;
}

describe("UsersView", () => {
  it("lists every account with its role and state, and marks the admin's own", async () => {
    const api = fakeApi([user({ username: "admin", role: "admin" }), user({ active: false })]);
    render(<UsersView api={api} session={ADMIN} />);
    expect((await screen.findByTestId("user-admin")).textContent).toContain("admin (you)");
    expect((screen.getByTestId("user-role-ivy") as HTMLSelectElement).value).toBe("instructor");
    expect(screen.getByTestId("user-ivy").textContent).toContain("disabled");
    expect(screen.getByTestId("user-toggle-ivy").textContent).toBe("enable");
  });

  it("changes a role, disables, and sets a password, then reads the list again", async () => {
    const api = fakeApi([user()]);
    render(<UsersView api={api} session={ADMIN} />);
    fireEvent.change(await screen.findByTestId("user-role-ivy"), { target: { value: "viewer" } });
    await waitFor(() => expect(api.setUserRole).toHaveBeenCalledWith("ivy", "viewer"));
    expect((await screen.findByTestId("users-notice")).textContent).toBe("ivy is now viewer");

    fireEvent.click(screen.getByTestId("user-toggle-ivy"));
    await waitFor(() => expect(api.setUserActive).toHaveBeenCalledWith("ivy", false));

    const field = screen.getByTestId("user-password-ivy") as HTMLInputElement;
    fireEvent.change(field, { target: { value: "a-new-password" } });
    fireEvent.click(screen.getByTestId("user-set-password-ivy"));
    await waitFor(() => expect(api.setUserPassword).toHaveBeenCalledWith("ivy", "a-new-password"));
    await waitFor(() => expect(field.value).toBe(""));
    expect(api.users.mock.calls.length).toBeGreaterThanOrEqual(4);
  });

  it("creates an account and shows the backend's refusal as is", async () => {
    const api = fakeApi([]);
    render(<UsersView api={api} session={ADMIN} />);
    await screen.findByTestId("users");
    fireEvent.change(screen.getByTestId("new-user-name"), { target: { value: "otto" } });
    fireEvent.change(screen.getByTestId("new-user-password"), { target: { value: "otto-pass" } });
    fireEvent.change(screen.getByTestId("new-user-role"), { target: { value: "operator" } });
    api.users.mockResolvedValue([user({ username: "admin", role: "admin" })]);
    fireEvent.click(screen.getByTestId("new-user-create"));
    await waitFor(() =>
      expect(api.createUser).toHaveBeenCalledWith("otto", "otto-pass", "operator"),
    );
    expect((await screen.findByTestId("users-notice")).textContent).toBe(
      "otto created as operator",
    );

    api.setUserActive.mockRejectedValueOnce(
      new ApiError(409, "admin is the last active admin: make another admin first"),
    );
    fireEvent.click(await screen.findByTestId("user-toggle-admin"));
    expect((await screen.findByTestId("users-error")).textContent).toContain("last active admin");
  });

  it("asks nothing of the backend for a non-admin", () => {
    const api = fakeApi([]);
    render(<UsersView api={api} session={{ token: "t", username: "otto", role: "operator" }} />);
    expect(screen.getByText(/needs the admin role \(you are operator\)/)).toBeTruthy();
    expect(api.users).not.toHaveBeenCalled();
  });
});
