/**
 * Wire types of the Troublemaker HTTP + WebSocket API.
 *
 * This file mirrors the backend contract by hand and is the only place the shapes are
 * declared; it is meant to be replaced by a client generated from the OpenAPI schema.
 * Times are unix seconds (float, backend clock); all quantities are SI.
 */

export type Role = "vut" | "target";

export type FieldState = "idle" | "armed" | "running" | "resetting" | "estopped";

export type RunState = "queued" | "armed" | "running" | "completed" | "aborted" | "cancelled";

/** A point in the map frame: x east, y north, metres; origin at the intersection centre. */
export type Point = [number, number];

export interface LoginRequest {
  username: string;
  password: string;
}

export interface LoginResponse {
  access_token: string;
  token_type: "bearer";
  username: string;
  role: string;
}

export interface ScenarioParameter {
  name: string;
  label: string;
  unit: string;
  min: number;
  max: number;
  default: number | null;
}

export interface Scenario {
  key: string;
  name: string;
  description: string;
  methods: string[];
  parameters: ScenarioParameter[];
}

export interface LaneMarking {
  points: Point[];
  style: "solid" | "dashed";
}

export interface VehicleShape {
  role: Role;
  length_m: number;
  width_m: number;
}

export interface MapBounds {
  xmin: number;
  xmax: number;
  ymin: number;
  ymax: number;
}

export interface ScenarioMap {
  bounds: MapBounds;
  road_polygons: Point[][];
  lane_markings: LaneMarking[];
  conflict_area: Point[];
  conflict_point: Point;
  routes: Record<string, Point[]>;
  vehicles: Record<string, VehicleShape>;
}

export interface RunResult {
  min_pet_s: number | null;
  signed_pet_s: number | null;
  /** Participant id that passed the conflict area first. */
  first: string | null;
  min_predicted_pet_s: number | null;
}

export interface Run {
  id: number;
  scenario_key: string;
  method: string;
  params: Record<string, number>;
  state: RunState;
  queue_position: number | null;
  created_at: number;
  armed_at: number | null;
  started_at: number | null;
  ended_at: number | null;
  result: RunResult | null;
  abort_reason: string | null;
}

export interface CreateRunRequest {
  scenario_key: string;
  method: string;
  params: Record<string, number>;
}

export interface Participant {
  id: string;
  role: Role;
  online: boolean;
  /** Seconds since the backend last heard from this participant; null if never. */
  age_s: number | null;
  rate_hz: number;
  ready: boolean;
  mode: string | null;
}

export interface FieldStatus {
  state: FieldState;
  /** Why the field cannot arm (or why it stopped); null when there is nothing to say. */
  reason: string | null;
  active_run_id: number | null;
  participants: Participant[];
}

export interface EstopResponse {
  ok: true;
}

/** Body of every non-2xx response. FastAPI validation errors (422) carry a list here. */
export interface ErrorBody {
  detail: string | Array<{ loc?: Array<string | number>; msg: string; type?: string }>;
}

export interface StateMessage {
  type: "state";
  participant: string;
  role: Role;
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

export interface PlannerMessage {
  type: "planner";
  run_id: number;
  t: number;
  predicted_pet_s: number | null;
  strategy: string | null;
  plan: Point[] | null;
}

export type LiveMessage = StateMessage | FieldMessage | RunMessage | PlannerMessage;
