// @vitest-environment node
import { describe, expect, it } from "vitest";
import { percentile } from "./stats";

describe("percentile", () => {
  it("uses the nearest rank and skips gaps", () => {
    const xs = [5, null, 1, 3, 2, 4, Number.NaN];
    expect(percentile(xs, 50)).toBe(3);
    expect(percentile(xs, 100)).toBe(5);
    expect(percentile(xs, 0)).toBe(1);
    expect(percentile(xs, 95)).toBe(5);
  });

  it("is null on no data", () => {
    expect(percentile([null], 50)).toBeNull();
  });
});
