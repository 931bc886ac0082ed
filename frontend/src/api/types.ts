/**
 * Wire types of the Troublemaker API, HTTP and WebSocket alike.
 *
 * What the backend sends is typed by `schema.gen.ts`, generated from its OpenAPI schema
 * (`npm run gen:api`; the build fails when it is out of date), which also publishes the frames
 * of the live stream (backend/live/frames.py); the names here are the app's for those types.
 * The one exception is the run's result, a free object in the schema (see `WithResult`).
 *
 * Times are unix seconds (float, backend clock); all quantities are SI.
 */
import type { components } from "./schema.gen";

type Schemas = components["schemas"];

export type Role = Schemas["VehicleOut"]["role"];

/** Roles of a logged-in user, weakest first (backend/auth/service.py). */
export const USER_ROLES = ["viewer", "operator", "instructor", "admin"] as const;
export type UserRole = (typeof USER_ROLES)[number];

/** `hold`: nothing arms until an instructor confirms the go (after an e-stop, or a crash). */
export type FieldState = Schemas["FieldStatus"]["state"];

export type RunState = Schemas["RunState"];

export type FixQuality = NonNullable<Schemas["ParticipantOut"]["fix"]>;

/** A point in the map frame: x east, y north, metres; origin at the intersection centre. */
export type Point = [number, number];

export type LoginRequest = Schemas["LoginRequest"];
export type LoginResponse = Schemas["TokenResponse"];
/** An account as an admin sees it (backend/auth/schemas.py). */
export type User = Schemas["UserOut"];

export type ScenarioParameter = Schemas["ParameterOut"];
export type Scenario = Schemas["ScenarioOut"];

export type VehicleShape = Schemas["VehicleOut"];
export type MapBounds = Schemas["MapBounds"];
export type ScenarioMap = Schemas["MapOut"];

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

/**
 * `T` with its `result` as {@link RunResult}: the schema has the run's result as a free object
 * until the backend types it (issue 16, typed results; then this and RunResult go).
 */
type WithResult<T extends { result: unknown }> = Omit<T, "result"> & { result: RunResult | null };

export type Run = WithResult<Schemas["RunOut"]>;
export type RunDetail = WithResult<Schemas["RunDetail"]>;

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

export type Participant = Schemas["ParticipantOut"];

/** The latest emergency stop: per participant, sent → acknowledged (backend/field/estop.py). */
export type Estop = Schemas["EstopOut"];
export type EstopParticipant = Schemas["EstopParticipantOut"];

export type FieldStatus = Schemas["FieldStatus"];

/** Body of every non-2xx response. FastAPI validation errors (422) carry a list here. */
export interface ErrorBody {
  detail: string | Array<{ loc?: Array<string | number>; msg: string; type?: string }>;
}

/** `GET /api/dashboards`: where the viser and Rerun viewers of this field are. */
export type Dashboards = Schemas["Dashboards"];

// --- WebSocket /api/live frames (backend/live/frames.py).

export type StateMessage = Schemas["StateFrame"];
/** One planner cycle's output for one target. */
export type PlannerMessage = Schemas["PlannerFrame"];

/** A frame of the live stream (a batch's frames are these too); a run's with its result. */
export type LiveMessage =
  | Exclude<Schemas["LiveFrame"], { type: "run" }>
  | (Omit<Schemas["RunFrame"], "run"> & { run: Run });
