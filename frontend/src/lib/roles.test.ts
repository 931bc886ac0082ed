// @vitest-environment node
import { describe, expect, it } from "vitest";
import { hasRole, roleHint } from "./roles";

describe("hasRole", () => {
  it("orders viewer < operator < instructor < admin", () => {
    expect(hasRole("admin", "instructor")).toBe(true);
    expect(hasRole("instructor", "instructor")).toBe(true);
    expect(hasRole("operator", "instructor")).toBe(false);
    expect(hasRole("viewer", "operator")).toBe(false);
  });

  it("allows nothing to an unknown role", () => {
    expect(hasRole("", "viewer")).toBe(false);
    expect(hasRole(undefined, "viewer")).toBe(false);
  });

  it("explains a refusal", () => {
    expect(roleHint("operator", "instructor")).toBe("needs the instructor role (you are operator)");
    expect(roleHint("admin", "instructor")).toBeUndefined();
  });
});
