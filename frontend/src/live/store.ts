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

export interface VehicleTrack {
  id: string;
  role: Role;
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

type RunListener = (run: Run) => void;

export class LiveStore {
  readonly vehicles = new Map<string, VehicleTrack>();
  field: Received<FieldStatus> | null = null;
  planner: Received<PlannerMessage> | null = null;
  socket: SocketState = "closed";
  openedAt: number | null = null;
  lastMessageAt: number | null = null;
  /** Estimate of (backend clock − local clock), seconds, from state messages. */
  clockOffsetS: number | null = null;
  /** Bumped on every change; renderers redraw when it moves. */
  version = 0;

  private readonly clock: () => number;
  private readonly runListeners = new Set<RunListener>();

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
    this.version += 1;
  }

  /** Field status from HTTP (initial load, fallback polling) or from the stream. */
  setField(status: FieldStatus): void {
    this.field = { value: status, receivedAt: this.clock() };
    this.version += 1;
  }

  onRun(listener: RunListener): () => void {
    this.runListeners.add(listener);
    return () => this.runListeners.delete(listener);
  }

  ingest(msg: LiveMessage): void {
    const now = this.clock();
    this.lastMessageAt = now;
    this.version += 1;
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
        this.planner = { value: msg, receivedAt: now };
        break;
      case "run":
        for (const l of this.runListeners) l(msg.run);
        break;
    }
  }

  /** Forget everything (on logout). */
  reset(): void {
    this.vehicles.clear();
    this.field = null;
    this.planner = null;
    this.lastMessageAt = null;
    this.openedAt = null;
    this.clockOffsetS = null;
    this.version += 1;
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
