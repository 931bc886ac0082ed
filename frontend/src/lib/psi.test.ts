import { describe, expect, it } from "vitest";
import type { Scenario } from "../api/types";
import { makeRun } from "../test/fixtures";
import { commandedPet, formatPsi, requestedPet, symmetricPetRange, whoFirst } from "./psi";

describe("whoFirst", () => {
  it("spells out the sign of ψ: > 0 the VUT first, < 0 the target", () => {
    expect(whoFirst(1.2)).toBe("VUT first by 1.20 s");
    expect(whoFirst(-2)).toBe("target first by 2.00 s");
    expect(whoFirst(0.001)).toBe("both at once");
    expect(whoFirst(null)).toBe("—");
    expect(formatPsi(-2.057, 3)).toBe("-2.057 s (target first by 2.057 s)");
    expect(formatPsi(undefined)).toBe("—");
  });
});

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

describe("commandedPet", () => {
  it("is the ψ the game was told when calibration moved it off ψ*, else none", () => {
    const told = makeRun({ method: "troublemaker", psi_command_s: -1.79 });
    expect(commandedPet(told, -1.5)).toBe(-1.79);
    expect(commandedPet(told, -1.79)).toBeNull(); // the same line twice says nothing
    expect(commandedPet(makeRun({ method: "troublemaker" }), -1.5)).toBeNull();
    expect(commandedPet(told, null)).toBeNull(); // the baseline aims at nothing
    expect(commandedPet(null, -1.5)).toBeNull();
  });
});

describe("symmetricPetRange", () => {
  it("ranges symmetrically over every finite value, at least ±6 s", () => {
    expect(symmetricPetRange([])).toEqual([-6, 6]);
    expect(symmetricPetRange([-2, 3, null])).toEqual([-6, 6]);
    expect(symmetricPetRange([-7.2, Number.POSITIVE_INFINITY])).toEqual([-8, 8]);
    expect(symmetricPetRange([9])).toEqual([-10, 10]);
  });
});
