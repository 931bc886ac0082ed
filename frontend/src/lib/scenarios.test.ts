import { describe, expect, it } from "vitest";
import type { Scenario } from "../api/types";
import { allMethods, scenarioChoices } from "./scenarios";

const scenario = (key: string, name: string, methods: string[]): Scenario => ({
  key,
  name,
  description: "",
  methods,
  parameters: [],
  participants: [],
  risk: { m_s: 6, n_s: 6 },
});

const scenarios = [
  scenario("left-turn", "Unprotected left turn", ["baseline", "troublemaker"]),
  scenario("crossing", "Crossing", ["troublemaker", "replay"]),
];

describe("scenario choices", () => {
  it("labels each key with the scenario's name", () => {
    expect(scenarioChoices(scenarios)).toEqual([
      { value: "left-turn", label: "Unprotected left turn" },
      { value: "crossing", label: "Crossing" },
    ]);
  });

  it("lists every method once, in the order first offered", () => {
    expect(allMethods(scenarios)).toEqual(["baseline", "troublemaker", "replay"]);
  });

  it("offers nothing while the scenarios are loading", () => {
    expect(scenarioChoices(null)).toEqual([]);
    expect(allMethods(null)).toEqual([]);
  });
});
