// @vitest-environment node
import { describe, expect, it } from "vitest";
import { hrefOf, parseRoute, type Route } from "./route";

describe("routes", () => {
  it.each<[string, Route]>([
    ["", { view: "live" }],
    ["#/", { view: "live" }],
    ["#/history", { view: "history" }],
    ["#/history/", { view: "history" }],
    ["#/runs/12", { view: "run", runId: 12 }],
    ["#/audit", { view: "audit" }],
    ["#/campaigns", { view: "campaigns" }],
    ["#/nonsense", { view: "live" }],
    ["#/runs/x", { view: "live" }],
  ])("%s", (hash, route) => {
    expect(parseRoute(hash)).toEqual(route);
  });

  it("round-trips", () => {
    for (const r of [{ view: "run", runId: 3 }, { view: "audit" }, { view: "live" }] as Route[]) {
      expect(parseRoute(hrefOf(r))).toEqual(r);
    }
  });
});
