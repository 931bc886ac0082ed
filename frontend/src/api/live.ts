/**
 * The live WebSocket (`/api/live`): one long-lived connection that reconnects by itself
 * with exponential backoff and jitter, and hands every parsed message to a callback.
 */
import type { SocketState } from "../lib/staleness";
import type { LiveMessage } from "./types";

/** Close codes taken to mean "the token was refused": never retried, the user must log in. */
export const AUTH_CLOSE_CODES: ReadonlySet<number> = new Set([1008, 4001, 4401, 4403]);

/**
 * The stream's URL.  `frames=batch`: the API sends what arrived together as one message
 * (`{"type": "batch", "frames": [...]}`), one send and one parse per batch instead of per frame,
 * which keeps the p99 lag well inside 100 ms at scale (docs/architecture.md, live stream).
 */
export function liveUrl(loc: Pick<Location, "protocol" | "host">, token: string): string {
  const scheme = loc.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${loc.host}/api/live?token=${encodeURIComponent(token)}&frames=batch`;
}

/**
 * Delay before reconnect attempt `attempt` (0-based): exponential from `initialMs`, capped
 * at `maxMs`, with "equal jitter" (between half and all of it) so many clients do not retry
 * in lockstep after a backend restart.
 */
export function backoffDelayMs(
  attempt: number,
  initialMs = 500,
  maxMs = 5000,
  random: () => number = Math.random,
): number {
  const base = Math.min(maxMs, initialMs * 2 ** Math.max(0, attempt));
  return base / 2 + random() * (base / 2);
}

const KNOWN_TYPES: ReadonlySet<unknown> = new Set<LiveMessage["type"]>([
  "state",
  "field",
  "run",
  "planner",
  "queue",
]);

function known(msg: unknown): LiveMessage | null {
  const m = msg as { type?: unknown } | null;
  return m && typeof m.type === "string" && KNOWN_TYPES.has(m.type) ? (m as LiveMessage) : null;
}

/** Parses one frame; returns null for anything that is not a known message. */
export function parseLiveMessage(data: unknown): LiveMessage | null {
  return parseLiveMessages(data)[0] ?? null;
}

/** The known messages of one WebSocket message: a single frame or a batch of them; anything
 * else (not JSON, unknown types, frames of a batch that are not known) is dropped. */
export function parseLiveMessages(data: unknown): LiveMessage[] {
  if (typeof data !== "string") return [];
  let msg: unknown;
  try {
    msg = JSON.parse(data);
  } catch {
    return []; // Not JSON: ignored, the stream goes on.
  }
  const batch = msg as { type?: unknown; frames?: unknown } | null;
  if (batch && batch.type === "batch") {
    if (!Array.isArray(batch.frames)) return [];
    return batch.frames.map(known).filter((m): m is LiveMessage => m !== null);
  }
  const one = known(msg);
  return one ? [one] : [];
}

export interface LiveOptions {
  url: string;
  onMessage: (msg: LiveMessage) => void;
  onSocketState: (state: SocketState) => void;
  onAuthFailure: () => void;
  WebSocketImpl?: typeof WebSocket;
  random?: () => number;
  initialBackoffMs?: number;
  maxBackoffMs?: number;
}

export class LiveConnection {
  private readonly opts: LiveOptions;
  private ws: WebSocket | null = null;
  private timer: ReturnType<typeof setTimeout> | null = null;
  private attempt = 0;
  private stopped = true;

  constructor(opts: LiveOptions) {
    this.opts = opts;
  }

  start(): void {
    if (!this.stopped) return;
    this.stopped = false;
    this.connect();
  }

  stop(): void {
    this.stopped = true;
    if (this.timer !== null) clearTimeout(this.timer);
    this.timer = null;
    const ws = this.ws;
    this.ws = null;
    if (ws) {
      ws.onopen = null;
      ws.onmessage = null;
      ws.onclose = null;
      ws.onerror = null;
      ws.close();
    }
    this.opts.onSocketState("closed");
  }

  private connect(): void {
    const Impl = this.opts.WebSocketImpl ?? WebSocket;
    this.opts.onSocketState("connecting");
    let ws: WebSocket;
    try {
      ws = new Impl(this.opts.url);
    } catch {
      this.scheduleReconnect();
      return;
    }
    this.ws = ws;
    let gotMessage = false;
    ws.onopen = () => this.opts.onSocketState("open");
    ws.onmessage = (ev: MessageEvent) => {
      if (!gotMessage) {
        // Only a connection that actually delivers data resets the backoff; one that opens
        // and drops at once keeps backing off.
        gotMessage = true;
        this.attempt = 0;
      }
      for (const msg of parseLiveMessages(ev.data)) this.opts.onMessage(msg);
    };
    ws.onclose = (ev: CloseEvent) => {
      this.ws = null;
      if (this.stopped) return;
      if (AUTH_CLOSE_CODES.has(ev.code)) {
        this.stopped = true;
        this.opts.onSocketState("closed");
        this.opts.onAuthFailure();
        return;
      }
      this.scheduleReconnect();
    };
    // An error is always followed by close, which does the reconnecting.
    ws.onerror = () => {};
  }

  private scheduleReconnect(): void {
    this.opts.onSocketState("closed");
    const delay = backoffDelayMs(
      this.attempt,
      this.opts.initialBackoffMs,
      this.opts.maxBackoffMs,
      this.opts.random,
    );
    this.attempt += 1;
    this.timer = setTimeout(() => {
      this.timer = null;
      if (!this.stopped) this.connect();
    }, delay);
  }
}
