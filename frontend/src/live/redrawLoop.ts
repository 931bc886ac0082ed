import type { LiveStore } from "./store";

export interface RedrawLoop {
  /** Draw at the next opportunity, e.g. after a resize cleared the canvas. */
  invalidate: () => void;
  stop: () => void;
}

/** The data arrive at 20 Hz; drawing more often than that only costs CPU. */
const MIN_INTERVAL_MS = 50;
/**
 * A frame lands on the display's 16.7 ms grid after it is asked for: waiting the full 50 ms and
 * then for the frame would drift to ~15 Hz, so the wait is shortened by this.
 */
const FRAME_SLACK_MS = 10;
/** Redraw this often without new data, so that ageing and the scrolling time axis show. */
const IDLE_INTERVAL_MS = 250;

/**
 * Calls `draw` inside an animation frame when the store changes: in the next frame if the last
 * draw is 40 ms or more ago (so a 20 Hz stream is painted about one frame after it arrives),
 * otherwise once that much time has passed; and every 250 ms without changes. Frames are
 * requested only when something will be drawn, so an idle page does not keep the 60 Hz frame
 * pipeline busy.
 */
export function startRedrawLoop(store: LiveStore, draw: () => void): RedrawLoop {
  let drawnAt = Number.NEGATIVE_INFINITY;
  let frame = 0;
  let wake: ReturnType<typeof setTimeout> | null = null;
  let stopped = false;

  const schedule = () => {
    if (stopped || frame !== 0 || wake !== null) return;
    const wait = MIN_INTERVAL_MS - FRAME_SLACK_MS - (performance.now() - drawnAt);
    if (wait > 0) {
      wake = setTimeout(() => {
        wake = null;
        schedule();
      }, wait);
      return;
    }
    frame = requestAnimationFrame(() => {
      frame = 0;
      drawnAt = performance.now();
      draw();
    });
  };

  const unsubscribe = store.onChange(schedule);
  const idle = setInterval(() => {
    if (performance.now() - drawnAt >= IDLE_INTERVAL_MS) schedule();
  }, IDLE_INTERVAL_MS / 5);
  schedule();
  return {
    invalidate: () => {
      drawnAt = Number.NEGATIVE_INFINITY;
      if (wake !== null) clearTimeout(wake);
      wake = null;
      schedule();
    },
    stop: () => {
      stopped = true;
      unsubscribe();
      clearInterval(idle);
      if (wake !== null) clearTimeout(wake);
      if (frame !== 0) cancelAnimationFrame(frame);
    },
  };
}

/**
 * A loop that draws once at start and then only when invalidated (coalesced into one
 * animation frame): for pictures that change on user input, like the replay at a scrubbed time.
 */
export function onDemandLoop(draw: () => void): RedrawLoop {
  let frame = 0;
  const request = () => {
    if (frame !== 0) return;
    frame = requestAnimationFrame(() => {
      frame = 0;
      draw();
    });
  };
  request();
  return {
    invalidate: request,
    stop: () => {
      if (frame !== 0) cancelAnimationFrame(frame);
      frame = 0;
    },
  };
}
