/**
 * How far the live map lags behind the stream: for every state message, the time from its
 * arrival in the page (the WebSocket handler) to the paint of the first map frame that shows
 * it, and from its sender's timestamp to that paint. Off unless enabled, so a day-long session
 * keeps nothing; the benchmark (benchmarks/live_view.py) enables it through
 * `window.__tmPaintLag` and drains the samples every few seconds.
 *
 * Not performance.mark(): marks stay in the page's performance timeline until cleared, one per
 * message, which is the unbounded growth this probe exists to catch.
 */

/**
 * One sample: [arrived (ms, performance.now()), arrival→paint (ms), sender→paint (ms),
 * sender→arrival (ms), sent (unix s, the sender's timestamp)].
 */
export type PaintLagSample = [number, number, number, number, number];

export interface PaintLagReport {
  samples: PaintLagSample[];
  /** Messages that arrived and are not painted yet. */
  pending: number;
  /** Frames painted since the last drain. */
  frames: number;
}

/** More pending arrivals than this means nothing paints: stop counting, the backlog is the news. */
const MAX_PENDING = 100_000;

export class PaintLagProbe {
  private enabled = false;
  private pendingArrived: number[] = [];
  /** Arrival on the wall clock (ms), to compare with the sender's unix timestamps. */
  private pendingArrivedWall: number[] = [];
  private pendingSent: number[] = [];
  private samples: PaintLagSample[] = [];
  private frames = 0;
  private readonly channel: MessageChannel | null;
  private readonly afterPaint: Array<() => void> = [];

  constructor() {
    // A message posted from inside requestAnimationFrame is delivered after that frame has
    // been rendered: the closest a page can get to "painted".
    this.channel = typeof MessageChannel === "undefined" ? null : new MessageChannel();
    if (this.channel) {
      this.channel.port1.onmessage = () => this.afterPaint.shift()?.();
    }
  }

  enable(): void {
    this.enabled = true;
  }

  disable(): void {
    this.enabled = false;
    this.pendingArrived = [];
    this.pendingArrivedWall = [];
    this.pendingSent = [];
  }

  get isEnabled(): boolean {
    return this.enabled;
  }

  /** A state message sent at `sentUnixS` (sender clock) has just arrived. */
  arrived(sentUnixS: number): void {
    if (!this.enabled || this.pendingArrived.length >= MAX_PENDING) return;
    this.pendingArrived.push(performance.now());
    this.pendingArrivedWall.push(Date.now());
    this.pendingSent.push(sentUnixS);
  }

  /** Called at the end of a map frame's drawing, inside its animation frame. */
  painted(): void {
    if (!this.enabled) return;
    const arrived = this.pendingArrived;
    const arrivedWall = this.pendingArrivedWall;
    const sent = this.pendingSent;
    this.pendingArrived = [];
    this.pendingArrivedWall = [];
    this.pendingSent = [];
    const record = () => {
      const now = performance.now();
      const nowWall = Date.now();
      this.frames += 1;
      for (let i = 0; i < arrived.length; i++) {
        const a = arrived[i] as number;
        const sentMs = (sent[i] as number) * 1000;
        const wall = arrivedWall[i] as number;
        this.samples.push([a, now - a, nowWall - sentMs, wall - sentMs, sent[i] as number]);
      }
    };
    if (this.channel) {
      this.afterPaint.push(record);
      this.channel.port2.postMessage(null);
    } else {
      record();
    }
  }

  /** The samples since the last drain (and forgets them). */
  drain(): PaintLagReport {
    const report = {
      samples: this.samples,
      pending: this.pendingArrived.length,
      frames: this.frames,
    };
    this.samples = [];
    this.frames = 0;
    return report;
  }
}

declare global {
  interface Window {
    __tmPaintLag?: PaintLagProbe;
  }
}
