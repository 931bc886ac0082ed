/**
 * Wire types of the Troublemaker API, HTTP and WebSocket alike.
 *
 * What the backend sends is typed by `schema.gen.ts`, generated from its OpenAPI schema
 * (`npm run gen:api`; the build fails when it is out of date), which also publishes the frames
 * of the live stream (backend/live/frames.py); the names here are the app's for those types.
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

/** The go/no-go of the run waiting to arm (backend/field/gonogo.py). */
export type GoNoGo = Schemas["GoNoGoOut"];
export type ParticipantGo = Schemas["ParticipantGoOut"];
export type GoCheckName = Schemas["GoCheckOut"]["name"];
export type ParticipantStop = Schemas["ParticipantStopOut"];
/** An operator's verdict on a run that has ended. */
export type Verdict = NonNullable<Schemas["RunOut"]["verdict"]>;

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

/** A run's measured outcome (solver/result.py, mirrored in backend/runs/schemas.py). */
export type RunResult = Schemas["RunResultOut"];
export type StandoffSummary = Schemas["StandoffSummary"];
export type Spread = Schemas["Spread"];
export type PlannerSummary = Schemas["PlannerSummary"];

export type Run = Schemas["RunOut"];
export type RunDetail = Schemas["RunDetail"];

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

/** Fields the backend defaults (a field campaign leaves them out). */
type CampaignDefaults = "where" | "round_size" | "repeat_invalid" | "vut";
export type CreateCampaignRequest = Omit<Schemas["CampaignCreate"], CampaignDefaults> &
  Partial<Pick<Schemas["CampaignCreate"], CampaignDefaults>>;
export type CampaignSpec = Schemas["CampaignSpec"];
export type CampaignProgress = Schemas["CampaignProgress"];
export type Campaign = Schemas["CampaignOut"];
export type CampaignRun = Schemas["CampaignRunOut"];
export type CampaignSummary = Schemas["CampaignSummary"];
export type PetEstimate = Schemas["EstimateOut"];
export type CampaignDetail = Schemas["CampaignDetail"];
export type CampaignCancelled = Schemas["CampaignCancelled"];
export type CampaignDraw = Schemas["DrawOut"];
export type SimulationProgress = Schemas["SimulationProgress"];

export interface CampaignFilters {
  limit?: number;
  offset?: number;
  scenario_key?: string;
  method?: string;
  sampling?: Sampling;
}

export type TelemetrySeries = Schemas["Series"];
/** One participant's link over a run, as the bridge measured it (backend/runs/links.py). */
export type LinkSummary = Schemas["LinkSummary"];
export type RunTelemetry = Schemas["RunTelemetry"];
export type RunTimeline = Schemas["RunTimeline"];
export type TimelineEvent = Schemas["TimelineEvent"];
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

/** A frame of the live stream (a batch's frames are these too). */
export type LiveMessage = Schemas["LiveFrame"];
