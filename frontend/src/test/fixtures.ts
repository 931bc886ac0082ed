import type { FieldStatus, Run, StateMessage } from "../api/types";

export function makeRun(overrides: Partial<Run> = {}): Run {
  return {
    id: 1,
    scenario_key: "left-turn",
    method: "baseline",
    params: {},
    state: "queued",
    queue_position: 1,
    created_at: 1_700_000_000,
    armed_at: null,
    started_at: null,
    ended_at: null,
    result: null,
    abort_reason: null,
    ...overrides,
  };
}

export function makeField(overrides: Partial<FieldStatus> = {}): FieldStatus {
  return {
    state: "idle",
    reason: null,
    active_run_id: null,
    participants: [],
    ...overrides,
  };
}

export function makeState(overrides: Partial<StateMessage> = {}): StateMessage {
  return {
    type: "state",
    participant: "t1",
    role: "target",
    t: 1_700_000_000,
    x: 0,
    y: 0,
    yaw_rad: 0,
    speed_mps: 3,
    accel_mps2: 0,
    seq: 1,
    ...overrides,
  };
}
