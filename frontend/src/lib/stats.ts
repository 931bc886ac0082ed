/** Nearest-rank percentile (p in [0, 100]) of the finite values, or null when there are none. */
export function percentile(values: Iterable<number | null>, p: number): number | null {
  const xs: number[] = [];
  for (const v of values) if (v !== null && Number.isFinite(v)) xs.push(v);
  if (xs.length === 0) return null;
  xs.sort((a, b) => a - b);
  const rank = Math.ceil((Math.min(100, Math.max(0, p)) / 100) * xs.length);
  return xs[Math.max(0, rank - 1)] as number;
}
