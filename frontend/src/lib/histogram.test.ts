import { describe, expect, it } from "vitest";
import { histogram } from "./histogram";

describe("histogram", () => {
  it("bins [lo, hi) and counts what falls outside", () => {
    const h = histogram([-6, -5.9, -0.01, 0, 0.49, 0.5, 5.99, 6, Number.NaN], -6, 6, 0.5);
    expect(h.bins.length).toBe(24);
    const count = (from: number) => h.bins.find((b) => b.from === from)?.count;
    expect(count(-6)).toBe(2); // -6 and -5.9
    expect(count(-0.5)).toBe(1); // -0.01
    expect(count(0)).toBe(2); // 0 and 0.49
    expect(count(0.5)).toBe(1);
    expect(count(5.5)).toBe(1); // 5.99
    expect(h.outside).toBe(2); // 6 (the upper edge is open) and NaN
    expect(h.bins.reduce((a, b) => a + b.count, 0)).toBe(7);
  });

  it("refuses bins that are not bins", () => {
    expect(() => histogram([1], 0, 1, 0)).toThrow(RangeError);
    expect(() => histogram([1], 1, 1, 0.5)).toThrow(RangeError);
  });
});
