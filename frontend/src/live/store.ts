/**
 * In-memory picture of the live stream. Messages are folded in as they arrive (no React
 * re-render per message); the canvas map and the speed chart read it once per animation
 * frame, the tables poll it a few times a second. Receive times are local unix seconds
 * (`clock()`), so staleness never depends on the backend's clock agreeing with ours.
 */
import type {
  FieldStatus,
  LiveMessage,
  PlannerMessage,
  Role,
  Run,
  StateMessage,
} from "../api/types";
import { RingBuffer } from "../lib/ringBuffer";
import { type LinkStatus, linkStatus, type SocketState } from "../lib/staleness";

/** Seconds of speed history kept and plotted. */
export const SPEED_WINDOW_S = 30;
/** Ring capacity: the window at up to 40 Hz, twice the nominal 20 Hz. */
const SPEED_CAPACITY = SPEED_WINDOW_S * 40;
/** A hole in a participant's stream longer than this is drawn as a break in its line. */
const SPEED_GAP_S = 0.5;

/** Seconds of planner output (predicted PET, cycle time) kept and plotted. */
export const PLANNER_WINDOW_S = 30;
/** The planner runs at 10 Hz per target; room for twice that. */
const PLANNER_CAPACITY = PLANNER_WINDOW_S * 20;

export interface VehicleTrack {
  id: string;
  role: Role | null;
  latest: StateMessage;
  /** Local unix seconds when `latest` arrived. */
  receivedAt: number;
  /** speed_mps against backend time t. */
  speed: RingBuffer;
}

export interface Received<T> {
  value: T;
  receivedAt: number;
}

/** The planner's output for one target of the current run. */
export interface PlannerTrack {
  /** The target, or "plan" for a backend that does not name it. */
  id: string;
  latest: Received<PlannerMessage>;
  /** predicted_psi_s (signed) against backend time t; null where the planner had no prediction. */
  pet: RingBuffer;
  /** cycle_ms against backend time t. */
  cycleMs: RingBuffer;
}

type RunListener = (run: Run) => void;
type QueueListener = () => void;

export class LiveStore {
  readonly vehicles = new Map<string, VehicleTrack>();
  /** Planner output per target, for the run in `plannerRunId` only. */
  readonly planners = new Map<string, PlannerTrack>();
  plannerRunId: number | null = null;
  field: Received<FieldStatus> | null = null;
  /** The newest planner frame of any target. */
  planner: Received<PlannerMessage> | null = null;
  socket: SocketState = "closed";
  openedAt: number | null = null;
  lastMessageAt: number | null = null;
  /** Estimate of (backend clock − local clock), seconds, from state messages. */
  clockOffsetS: number | null = null;

  private readonly clock: () => number;
  private readonly changeListeners = new Set<() => void>();
  private readonly runListeners = new Set<RunListener>();
  private readonly queueListeners = new Set<QueueListener>();
  private readonly openListeners = new Set<() => void>();

  constructor(clock: () => number = () => Date.now() / 1000) {
    this.clock = clock;
  }

  now(): number {
    return this.clock();
  }

  /** Best estimate of the backend's current time, for the chart's right edge. */
  serverNow(): number {
    return this.clock() + (this.clockOffsetS ?? 0);
  }

  link(): LinkStatus {
    return linkStatus(this.socket, this.openedAt, this.lastMessageAt, this.clock());
  }

  setSocketState(state: SocketState): void {
    if (state === this.socket) return;
    this.socket = state;
    if (state === "open") this.openedAt = this.clock();
    this.changed();
    if (state === "open") for (const l of this.openListeners) l();
  }

  /**
   * Called each time the live socket opens: what changed while it was closed was not
   * streamed, so whoever keeps data up to date from the stream fetches it again.
   */
  onOpen(listener: () => void): () => void {
    this.openListeners.add(listener);
    return () => this.openListeners.delete(listener);
  }

  /** Field status from HTTP (initial load, fallback polling) or from the stream. */
  setField(status: FieldStatus): void {
    this.field = { value: status, receivedAt: this.clock() };
    this.changed();
  }

  /** Called after every change, synchronously: the renderers schedule a redraw. */
  onChange(listener: () => void): () => void {
    this.changeListeners.add(listener);
    return () => this.changeListeners.delete(listener);
  }

  private changed(): void {
    for (const l of this.changeListeners) l();
  }

  onRun(listener: RunListener): () => void {
    this.runListeners.add(listener);
    return () => this.runListeners.delete(listener);
  }

  /** Called when the backend says the queue changed (a run joined, left or moved in it). */
  onQueue(listener: QueueListener): () => void {
    this.queueListeners.add(listener);
    return () => this.queueListeners.delete(listener);
  }

  ingest(msg: LiveMessage): void {
    const now = this.clock();
    this.lastMessageAt = now;
    switch (msg.type) {
      case "state":
        this.ingestState(msg, now);
        break;
      case "field": {
        const { type: _type, ...status } = msg;
        this.field = { value: status, receivedAt: now };
        break;
      }
      case "planner":
        this.ingestPlanner(msg, now);
        break;
      case "run":
        for (const l of this.runListeners) l(msg.run);
        break;
      case "queue":
        for (const l of this.queueListeners) l();
        break;
    }
    this.changed();
  }

  /** Forget everything (on logout). */
  reset(): void {
    this.vehicles.clear();
    this.field = null;
    this.planner = null;
    this.planners.clear();
    this.plannerRunId = null;
    this.lastMessageAt = null;
    this.openedAt = null;
    this.clockOffsetS = null;
    this.changed();
  }

  private ingestPlanner(msg: PlannerMessage, now: number): void {
    const received = { value: msg, receivedAt: now };
    this.planner = received;
    // A new run's charts start empty: mixing two runs' predictions would mislead.
    if (msg.run_id !== this.plannerRunId) {
      this.planners.clear();
      this.plannerRunId = msg.run_id;
    }
    const id = msg.participant ?? "plan";
    let track = this.planners.get(id);
    if (!track) {
      track = {
        id,
        latest: received,
        pet: new RingBuffer(PLANNER_CAPACITY),
        cycleMs: new RingBuffer(PLANNER_CAPACITY),
      };
      this.planners.set(id, track);
    }
    const lastT = track.pet.lastT;
    if (lastT !== null && msg.t <= lastT) return;
    if (lastT !== null && msg.t - lastT > SPEED_GAP_S) {
      track.pet.push(lastT + 1e-3, null);
      track.cycleMs.push(lastT + 1e-3, null);
    }
    // Signed, as ψ* and the severe band on the same axis are.
    track.pet.push(msg.t, msg.predicted_psi_s ?? null);
    track.cycleMs.push(msg.t, msg.cycle_ms ?? null);
    track.latest = received;
  }

  private ingestState(msg: StateMessage, now: number): void {
    const offset = msg.t - now;
    // Smoothed so one delayed frame does not jolt the chart's time axis.
    this.clockOffsetS =
      this.clockOffsetS === null ? offset : this.clockOffsetS + 0.1 * (offset - this.clockOffsetS);

    let track = this.vehicles.get(msg.participant);
    if (!track) {
      track = {
        id: msg.participant,
        role: msg.role,
        latest: msg,
        receivedAt: now,
        speed: new RingBuffer(SPEED_CAPACITY),
      };
      this.vehicles.set(msg.participant, track);
    }
    const lastT = track.speed.lastT;
    if (lastT !== null && msg.t <= lastT) return; // duplicate or out of order: keep the newest
    if (lastT !== null && msg.t - lastT > SPEED_GAP_S) track.speed.push(lastT + 1e-3, null);
    track.speed.push(msg.t, msg.speed_mps);
    track.latest = msg;
    track.role = msg.role;
    track.receivedAt = now;
  }
}
