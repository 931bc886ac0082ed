/** One bin [from, from + width) and how many values fell in it. */
export interface Bin {
  from: number;
  count: number;
}

/** Counts of values in equal bins over [lo, hi); values outside, or not finite, are left out. */
export interface Histogram {
  width: number;
  bins: Bin[];
  /** How many values fell outside [lo, hi) or were not numbers. */
  outside: number;
}

export function histogram(
  values: readonly number[],
  lo: number,
  hi: number,
  width: number,
): Histogram {
  if (!(width > 0 && hi > lo)) throw new RangeError(`bad bins: [${lo}, ${hi}) by ${width}`);
  const n = Math.ceil((hi - lo) / width - 1e-9);
  const bins: Bin[] = Array.from({ length: n }, (_, i) => ({ from: lo + i * width, count: 0 }));
  let outside = 0;
  for (const v of values) {
    const bin = Number.isFinite(v) ? bins[Math.floor((v - lo) / width)] : undefined;
    if (bin) bin.count += 1;
    else outside += 1;
  }
  return { width, bins, outside };
}
