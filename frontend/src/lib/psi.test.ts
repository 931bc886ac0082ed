import { describe, expect, it } from "vitest";
import type { Scenario } from "../api/types";
import { makeRun } from "../test/fixtures";
import { requestedPet } from "./psi";

const scenario = {
  key: "left-turn",
  parameters: [{ name: "target_pet_s", label: "ψ*", unit: "s", min: -6, max: 6, default: -1.5 }],
} as unknown as Scenario;

describe("requestedPet", () => {
  it("is the run's own ψ*, else the scenario's default", () => {
    const run = makeRun({ method: "troublemaker", params: { target_pet_s: 2 } });
    expect(requestedPet(run, scenario)).toBe(2);
    expect(requestedPet(makeRun({ method: "troublemaker" }), scenario)).toBe(-1.5);
  });

  it("is none for the baseline, which ignores it", () => {
    const run = makeRun({ method: "baseline", params: { target_pet_s: 2 } });
    expect(requestedPet(run, scenario)).toBeNull();
    expect(requestedPet(null, scenario)).toBeNull();
  });
});
