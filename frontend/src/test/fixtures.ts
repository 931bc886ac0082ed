import type { FieldStatus, Run, RunDetail, StateMessage } from "../api/types";

export function makeRun(overrides: Partial<Run> = {}): Run {
  return {
    id: 1,
    scenario_key: "left-turn",
    method: "baseline",
    params: {},
    state: "queued",
    queue_position: 1,
    created_by: "admin",
    created_at: 1_700_000_000,
    armed_at: null,
    started_at: null,
    ended_at: null,
    result: null,
    abort_reason: null,
    ...overrides,
  };
}

export function makeRunDetail(overrides: Partial<RunDetail> = {}): RunDetail {
  return { ...makeRun(), events: [], metrics: [], ...overrides };
}

export function makeField(overrides: Partial<FieldStatus> = {}): FieldStatus {
  return {
    field_id: "f1",
    state: "idle",
    reason: null,
    active_run_id: null,
    estop_latched: false,
    database_ok: true,
    participants: [],
    services: [],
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
