/**
 * Fixed-capacity ring buffer of (t, value) samples, oldest overwritten first.
 *
 * Memory is allocated once (two Float64Arrays), so a 20 Hz stream never grows the heap.
 * A `null` value is stored as NaN and read back as `null`: it marks a gap in the stream
 * (a chart draws a break there instead of joining across missing data).
 */
export class RingBuffer {
  readonly capacity: number;
  private readonly ts: Float64Array;
  private readonly vs: Float64Array;
  private start = 0;
  private count = 0;

  constructor(capacity: number) {
    if (!Number.isInteger(capacity) || capacity < 1) {
      throw new RangeError(`ring buffer capacity must be a positive integer, got ${capacity}`);
    }
    this.capacity = capacity;
    this.ts = new Float64Array(capacity);
    this.vs = new Float64Array(capacity);
  }

  get length(): number {
    return this.count;
  }

  /** Time of the newest sample, or null when empty. */
  get lastT(): number | null {
    if (this.count === 0) return null;
    return this.ts[(this.start + this.count - 1) % this.capacity] ?? null;
  }

  push(t: number, value: number | null): void {
    const end = (this.start + this.count) % this.capacity;
    this.ts[end] = t;
    this.vs[end] = value === null ? Number.NaN : value;
    if (this.count < this.capacity) this.count += 1;
    else this.start = (this.start + 1) % this.capacity;
  }

  clear(): void {
    this.start = 0;
    this.count = 0;
  }

  /**
   * Samples in insertion order with `t >= tMin` (all when omitted), as plain arrays ready
   * for a chart. Assumes samples were pushed in non-decreasing t.
   */
  toArrays(tMin = Number.NEGATIVE_INFINITY): [number[], (number | null)[]] {
    const outT: number[] = [];
    const outV: (number | null)[] = [];
    for (let i = 0; i < this.count; i++) {
      const k = (this.start + i) % this.capacity;
      const t = this.ts[k] as number;
      if (t < tMin) continue;
      const v = this.vs[k] as number;
      outT.push(t);
      outV.push(Number.isNaN(v) ? null : v);
    }
    return [outT, outV];
  }
}
