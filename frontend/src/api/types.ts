/**
 * Wire types of the Troublemaker API.
 *
 * HTTP shapes come from `schema.gen.ts`, generated from the backend's OpenAPI schema
 * (`npm run gen:api`; the build fails when it is out of date). Where the schema is looser
 * than the contract the backend actually keeps (a plain `str` for an enumerated state, a
 * free `dict` for the run result), the type is refined here, field by field, with
 * {@link Refine}: the rest of the shape still follows the schema, so a renamed or removed
 * field fails the type check. The WebSocket frames are not part of OpenAPI and are declared
 * by hand at the end of this file.
 *
 * Times are unix seconds (float, backend clock); all quantities are SI.
 */
import type { components } from "./schema.gen";

type Schemas = components["schemas"];

/** `T` with the fields named in `R` replaced by `R`'s (narrower) types. */
type Refine<T, R extends { [K in keyof R]: K extends keyof T ? unknown : never }> = Omit<
  T,
  keyof R
> &
  R;

export type Role = "vut" | "target";

/** Roles of a logged-in user, weakest first (backend/auth/service.py). */
export const USER_ROLES = ["viewer", "operator", "instructor", "admin"] as const;
export type UserRole = (typeof USER_ROLES)[number];

/** `hold`: nothing arms until an instructor confirms the go (after an e-stop, or a crash). */
export type FieldState = "idle" | "armed" | "running" | "resetting" | "estopped" | "hold";

export type RunState = "queued" | "armed" | "running" | "completed" | "aborted" | "cancelled";

export type FixQuality = "rtk_fixed" | "rtk_float" | "dgps" | "gps" | "none";

/** A point in the map frame: x east, y north, metres; origin at the intersection centre. */
export type Point = [number, number];

export type LoginRequest = Schemas["LoginRequest"];
export type LoginResponse = Schemas["TokenResponse"];
/** An account as an admin sees it (backend/auth/schemas.py). */
export type User = Schemas["UserOut"];

export type ScenarioParameter = Schemas["ParameterOut"];
export type Scenario = Schemas["ScenarioOut"];

export type LaneMarking = Refine<Schemas["LaneMarking"], { style: "solid" | "dashed" }>;
export type VehicleShape = Refine<Schemas["VehicleOut"], { role: Role }>;

export interface MapBounds {
  xmin: number;
  xmax: number;
  ymin: number;
  ymax: number;
}

export type ScenarioMap = Refine<
  Schemas["MapOut"],
  {
    bounds: MapBounds;
    lane_markings: LaneMarking[];
    vehicles: Record<string, VehicleShape>;
  }
>;

/** What the worker writes when a run ends (backend/worker/executor.py, solver/closedloop.py). */
export interface RunResult {
  /** Smallest measured |PET|, s; null when the conflict area was never shared. */
  min_pet_s: number | null;
  /** Measured PET with its sign, s: > 0 when the VUT passed first. */
  signed_pet_s: number | null;
  /** Which vehicle left the conflict area first: "vut" or "target" (solver/pet.py). */
  first: string | null;
  min_predicted_pet_s: number | null;
  valid?: boolean | null;
  invalid_reason?: string | null;
  /** When the target's trigger fired (unix s), null if it never did. */
  trigger_t_s?: number | null;
  /** Why the run ended, in the worker's words. */
  end_reason?: string | null;
  /** State samples the worker used, per participant. */
  samples?: Record<string, number> | null;
  /** Method troublemaker: the requested signed PET ψ*, s. */
  target_pet_s?: number | null;
  /** Method troublemaker: the ψ the game aimed at, s (ψ* unless a campaign calibrated it). */
  psi_command_s?: number | null;
  /** Method troublemaker: |ψ − ψ*|, s; null without a measured PET. */
  pet_error_s?: number | null;
  /** Method troublemaker: how the game's planner did (solver/closedloop.py). */
  planner?: PlannerSummary | null;
  /** Per target, the standoff at the conflict area the target resolved (solver/standoff.py). */
  standoff?: Record<string, StandoffSummary> | null;
  /** When the first standoff was resolved, s since the run's start; null if none was. */
  standoff_resolved_at_s?: number | null;
}

/** A standoff: what the target did, and when (s since the run's start; null: did not happen). */
export interface StandoffSummary {
  /** "yield" (held, the VUT got the way), "clear" (drove out of the area) or "hold". */
  action: string;
  began_at_s: number;
  decided_at_s: number;
  resolved_at_s: number | null;
  /** The target could not resolve it safely: the run was stopped. */
  unresolved_at_s: number | null;
  released_at_s: number | null;
}

/** Median, 99th percentile and maximum of a duration, ms. */
export interface Spread {
  median: number | null;
  p99: number | null;
  max: number | null;
}

export interface PlannerSummary {
  cycles: number;
  failed_solves: number;
  fallbacks: number;
  solve_ms: Spread;
  cycle_ms: Spread;
  /** Cycles per strategy, e.g. {rush: 40, yield: 12}. */
  strategies: Record<string, number>;
  final_strategy: string | null;
  last_failure: string | null;
}

export type Run = Refine<
  Schemas["RunOut"],
  { state: RunState; params: Record<string, number>; result: RunResult | null }
>;

export type RunEvent = Refine<
  Schemas["RunEventOut"],
  { from_state: RunState | null; to_state: RunState }
>;

/** One criterion of a run: what was measured against what was expected (CARLA style). */
export interface Metric {
  name: string;
  value: number | null;
  expected: number | null;
  units: string | null;
}

export type RunDetail = Refine<
  Schemas["RunDetail"],
  {
    state: RunState;
    params: Record<string, number>;
    result: RunResult | null;
    events: RunEvent[];
    metrics: Metric[];
  }
>;

export type CreateRunRequest = Schemas["RunCreate"];

export interface RunFilters {
  limit?: number;
  offset?: number;
  state?: RunState;
  method?: string;
  scenario_key?: string;
  campaign_id?: number;
}

/** How a campaign's ψ* are drawn (docs/exposure.md): one fixed value, p, or a proposal q. */
export type Sampling = Schemas["CampaignCreate"]["sampling"];
export const SAMPLINGS: Sampling[] = ["fixed", "naturalistic", "proposal"];

export type CreateCampaignRequest = Schemas["CampaignCreate"];
export type CampaignSpec = Schemas["CampaignSpec"];
export type CampaignProgress = Schemas["CampaignProgress"];
export type Campaign = Schemas["CampaignOut"];
export type CampaignRun = Schemas["CampaignRunOut"];
export type CampaignSummary = Schemas["CampaignSummary"];
export type PetEstimate = Schemas["EstimateOut"];
export type CampaignDetail = Schemas["CampaignDetail"];
export type CampaignCancelled = Schemas["CampaignCancelled"];

export interface CampaignFilters {
  limit?: number;
  offset?: number;
  scenario_key?: string;
  method?: string;
  sampling?: Sampling;
}

export type TelemetrySeries = Schemas["Series"];
export type RunTelemetry = Schemas["RunTelemetry"];
/** One target's persisted planner output over a run. */
export type PlannerSeries = Schemas["PlannerSeries"];

export type AuditEntry = Schemas["AuditOut"];

export type Participant = Refine<
  Schemas["ParticipantOut"],
  {
    role: Role | null;
    watchdog: "ok" | "tripped" | null;
    fix: FixQuality | null;
  }
>;

/** The latest emergency stop: per participant, sent → acknowledged (backend/field/estop.py). */
export type Estop = Schemas["EstopOut"];
export type EstopParticipant = Schemas["EstopParticipantOut"];

export type FieldStatus = Refine<
  Schemas["FieldStatus"],
  { state: FieldState; participants: Participant[] }
>;

/** Body of every non-2xx response. FastAPI validation errors (422) carry a list here. */
export interface ErrorBody {
  detail: string | Array<{ loc?: Array<string | number>; msg: string; type?: string }>;
}

/** `GET /api/dashboards`: where the viser and Rerun viewers of this field are. */
export type Dashboards = Schemas["Dashboards"];

// --- WebSocket /api/live frames (not in OpenAPI; backend/live/hub.py, backend/live).

export interface StateMessage {
  type: "state";
  participant: string;
  /** Null for a participant that no scenario names (drawn as a generic target). */
  role: Role | null;
  /** Sender clock, unix s. */
  t: number;
  x: number;
  y: number;
  yaw_rad: number;
  speed_mps: number;
  accel_mps2: number;
  seq: number;
}

export interface FieldMessage extends FieldStatus {
  type: "field";
}

export interface RunMessage {
  type: "run";
  run: Run;
}

/** The queue was reordered: refetch it. */
export interface QueueMessage {
  type: "queue";
}

/** One planner cycle's output for one target. */
export interface PlannerMessage {
  type: "planner";
  run_id: number;
  /** The target this plan is for; older backends did not send it. */
  participant?: string;
  t: number;
  predicted_pet_s: number | null;
  /** The game's current strategy ("rush", "yield"); null for the baseline. */
  strategy: string | null;
  plan: Point[] | null;
  /** Wall time of the planner cycle that produced this, ms. */
  cycle_ms?: number | null;
  /** Something the operator must see now (a standoff at the conflict area); null otherwise. */
  alarm?: string | null;
}

export type LiveMessage = StateMessage | FieldMessage | RunMessage | QueueMessage | PlannerMessage;
