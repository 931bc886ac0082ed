import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import { parseRoute } from "../lib/route";
import { Header } from "./Header";

function renderHeader(role: string) {
  return render(
    <Header
      session={{ token: "t", username: "u", role }}
      field={null}
      link={null}
      now={0}
      route={{ view: "live" }}
      dashboards={null}
      onLogout={() => {}}
      onEstop={null}
    />,
  );
}

describe("Header", () => {
  it("links the Users view for admins only", () => {
    renderHeader("admin");
    const link = screen.getByTestId("nav-users") as HTMLAnchorElement;
    expect(link.getAttribute("href")).toBe("#/users");
    expect(parseRoute(link.getAttribute("href") ?? "")).toEqual({ view: "users" });
  });

  it.each(["viewer", "operator", "instructor"])("shows no Users link to a %s", (role) => {
    renderHeader(role);
    expect(screen.getByTestId("nav-audit")).toBeTruthy();
    expect(screen.queryByTestId("nav-users")).toBeNull();
  });
});
