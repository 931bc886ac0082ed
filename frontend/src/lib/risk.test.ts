// @vitest-environment node
import { describe, expect, it } from "vitest";
import { riskBand, riskLevel, riskValue, SEVERE_RISK } from "./risk";

describe("riskValue", () => {
  it("is 1 at the vertex and 0 at -m and n (m = n = 6 s)", () => {
    expect(riskValue(0, 6, 6)).toBe(1);
    expect(riskValue(6, 6, 6)).toBeCloseTo(0);
    expect(riskValue(-6, 6, 6)).toBeCloseTo(0);
  });

  it("is clipped to [0, 1]", () => {
    expect(riskValue(10, 6, 6)).toBe(0);
    expect(riskValue(-40, 6, 6)).toBe(0);
    expect(riskValue(1, 4, 8)).toBeLessThanOrEqual(1);
    expect(riskValue(2, 4, 8)).toBe(1);
  });

  it("matches the paper's severe threshold at |ψ| = 2.32 s", () => {
    expect(riskValue(2.32, 6, 6)).toBeCloseTo(SEVERE_RISK, 2);
    expect(riskValue(-2.32, 6, 6)).toBeCloseTo(SEVERE_RISK, 2);
  });

  it("follows the asymmetric form when m ≠ n", () => {
    // m = 4, n = 8, ψ = 6: 1 − (36 − 24)/32 = 0.625
    expect(riskValue(6, 4, 8)).toBeCloseTo(0.625);
    expect(riskValue(8, 4, 8)).toBeCloseTo(0);
    expect(riskValue(-4, 4, 8)).toBeCloseTo(0);
  });

  it("refuses non-positive knobs", () => {
    expect(() => riskValue(0, 0, 6)).toThrow(RangeError);
  });
});

describe("riskBand", () => {
  it("gives the severe PET interval", () => {
    const [lo, hi] = riskBand(SEVERE_RISK, 6, 6);
    expect(lo).toBeCloseTo(-2.324, 2);
    expect(hi).toBeCloseTo(2.324, 2);
    expect(riskValue(hi, 6, 6)).toBeCloseTo(SEVERE_RISK);
  });
});

describe("riskLevel", () => {
  it.each([
    [null, "none"],
    [0.1, "low"],
    [0.6, "elevated"],
    [0.85, "elevated"],
    [0.86, "severe"],
  ] as const)("%s is %s", (r, level) => {
    expect(riskLevel(r)).toBe(level);
  });
});
