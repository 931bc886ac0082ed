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
    ["#/campaigns/4", { view: "campaign", campaignId: 4 }],
    ["#/nonsense", { view: "live" }],
    ["#/runs/x", { view: "live" }],
  ])("%s", (hash, route) => {
    expect(parseRoute(hash)).toEqual(route);
  });

  it("round-trips", () => {
    const routes: Route[] = [
      { view: "run", runId: 3 },
      { view: "campaign", campaignId: 5 },
      { view: "audit" },
      { view: "live" },
    ];
    for (const r of routes) {
      expect(parseRoute(hrefOf(r))).toEqual(r);
    }
  });
});
