import type {
  CampaignDetail,
  CampaignRun,
  CampaignSummary,
  FieldStatus,
  Run,
  RunDetail,
  StateMessage,
} from "../api/types";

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
    campaign_id: null,
    psi_target_s: null,
    psi_command_s: null,
    weight: null,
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
    hold_reason: null,
    hold_allows_reset: false,
    estop: null,
    database_ok: true,
    participants: [],
    services: [],
    gonogo: {
      run_id: null,
      generation: 0,
      go: false,
      reason: "no run to arm",
      required: true,
      confirmed: false,
      confirmed_by: null,
      confirmed_at: null,
      participants: [],
    },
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

export function makeCampaignRun(overrides: Partial<CampaignRun> = {}): CampaignRun {
  return {
    id: 10,
    index: 1,
    state: "queued",
    queue_position: 1,
    started_at: null,
    ended_at: null,
    abort_reason: null,
    psi_target_s: -1.2,
    psi_command_s: null,
    weight: 0.5,
    clipped: false,
    start_offset_m: 0,
    signed_pet_s: null,
    pet_error_s: null,
    risk: null,
    severe: null,
    vut_max_jerk_mps3: null,
    collision: null,
    valid: null,
    invalid_reasons: [],
    measured: false,
    ...overrides,
  };
}

export function makeCampaignSummary(overrides: Partial<CampaignSummary> = {}): CampaignSummary {
  return {
    runs: 2,
    valid_runs: 2,
    invalid_by_reason: {},
    mean_min_pet_error_s: 0.31,
    mean_min_pet_error_se_s: 0.05,
    vut_max_jerk_mps3: 2.1,
    vut_max_jerk_max_mps3: 2.4,
    velocity_hausdorff: 0.123,
    severe_conflict_rate: 0.5,
    severe_conflict_ci: [0.09, 0.91],
    collisions: 0,
    collisions_started_by_target: 0,
    collisions_started_by_vut: 0,
    overlaps: 0,
    overlaps_started_by_target: 0,
    target_limit_runs: 0,
    p_severe_under_p: null,
    unmeasured_run_ids: [],
    ...overrides,
  };
}

export function makeCampaignDetail(overrides: Partial<CampaignDetail> = {}): CampaignDetail {
  return {
    id: 3,
    kind: "field",
    draws: [],
    spec: {
      scenario_key: "left-turn",
      method: "baseline",
      sampling: "proposal",
      runs: 2,
      seed: 7,
      pet_s: null,
      proposal_mean_s: 0,
      proposal_std_s: 1.4,
      calibrate: false,
      start_spread_m: 0,
    },
    data_source: "left_turn_pet.csv",
    data_provenance: "simulated",
    created_by: "admin",
    created_at: 1_700_000_000,
    status: "active",
    progress: {
      total: 2,
      queued: 2,
      armed: 0,
      running: 0,
      completed: 0,
      aborted: 0,
      cancelled: 0,
    },
    runs: [makeCampaignRun(), makeCampaignRun({ id: 11, index: 2, queue_position: 2 })],
    summary: null,
    risk: { m_s: 6, n_s: 6 },
    ...overrides,
  };
}
