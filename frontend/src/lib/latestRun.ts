import type { Run } from "../api/types";

/**
 * Of two copies of one run (the list as fetched, and the run frame the live stream pushed),
 * the one further along: an ended run is never shown running again, nor a started one armed.
 * Between copies equally far along, `pushed` (the stream's) wins. The list is refetched on
 * every run frame, but the answer to a fetch that started before the run ended can arrive
 * after the frame that says so: "Latest runs" showed RUNNING while the field was resetting.
 */
export function latestRun(fetched: Run, pushed: Run | undefined): Run {
  if (pushed === undefined || pushed.id !== fetched.id) return fetched;
  const stage = (r: Run) => (r.ended_at !== null ? 2 : r.started_at !== null ? 1 : 0);
  return stage(fetched) > stage(pushed) ? fetched : pushed;
}

/** `runs` with each run replaced by its pushed copy where that is further along. */
export function withPushed(runs: readonly Run[] | null, pushed: ReadonlyMap<number, Run>) {
  return runs === null ? null : runs.map((r) => latestRun(r, pushed.get(r.id)));
}
