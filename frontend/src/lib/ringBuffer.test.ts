// @vitest-environment node
import { describe, expect, it } from "vitest";
import { RingBuffer } from "./ringBuffer";

describe("RingBuffer", () => {
  it("returns samples in insertion order before it is full", () => {
    const rb = new RingBuffer(4);
    rb.push(1, 10);
    rb.push(2, 20);
    expect(rb.length).toBe(2);
    expect(rb.lastT).toBe(2);
    expect(rb.toArrays()).toEqual([
      [1, 2],
      [10, 20],
    ]);
  });

  it("overwrites the oldest samples once full and stays bounded", () => {
    const rb = new RingBuffer(3);
    for (let i = 1; i <= 7; i++) rb.push(i, i * 10);
    expect(rb.length).toBe(3);
    expect(rb.toArrays()).toEqual([
      [5, 6, 7],
      [50, 60, 70],
    ]);
    expect(rb.lastT).toBe(7);
  });

  it("filters by tMin across the wrap point", () => {
    const rb = new RingBuffer(4);
    for (let i = 1; i <= 6; i++) rb.push(i, i);
    // Storage now wraps: [5, 6, 3, 4]; the filter must still see time order.
    expect(rb.toArrays(4)).toEqual([
      [4, 5, 6],
      [4, 5, 6],
    ]);
  });

  it("keeps null as a gap marker", () => {
    const rb = new RingBuffer(4);
    rb.push(1, 1.5);
    rb.push(1.001, null);
    rb.push(3, 0);
    expect(rb.toArrays()).toEqual([
      [1, 1.001, 3],
      [1.5, null, 0],
    ]);
  });

  it("is empty after clear", () => {
    const rb = new RingBuffer(2);
    rb.push(1, 1);
    rb.clear();
    expect(rb.length).toBe(0);
    expect(rb.lastT).toBeNull();
    expect(rb.toArrays()).toEqual([[], []]);
  });

  it("rejects a non-positive capacity", () => {
    expect(() => new RingBuffer(0)).toThrow(RangeError);
    expect(() => new RingBuffer(2.5)).toThrow(RangeError);
  });
});
