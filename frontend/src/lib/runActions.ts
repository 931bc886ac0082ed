import type { RunAction } from "../api/client";
import type { Run, RunState } from "../api/types";

export type { RunAction };

const ALLOWED: Record<RunAction, readonly RunState[]> = {
  start: ["armed"],
  stop: ["running"],
  cancel: ["queued", "armed"],
};

/** Whether the operator may ask for `action` on `run` in its current state. */
export function canDo(run: Pick<Run, "state">, action: RunAction): boolean {
  return ALLOWED[action].includes(run.state);
}
