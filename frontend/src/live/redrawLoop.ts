import type { LiveStore } from "./store";

export interface RedrawLoop {
  /** Draw at the next opportunity, e.g. after a resize cleared the canvas. */
  invalidate: () => void;
  stop: () => void;
}

/** The data arrive at 20 Hz; drawing more often than that only costs CPU. */
const MIN_INTERVAL_MS = 50;
const TICK_SLACK_MS = 10;
/**
 * Redraw this often without new data (checked at 20 Hz, so 250–300 ms), so that ageing and
 * the scrolling time axis show on their own.
 */
const IDLE_INTERVAL_MS = 250;

/**
 * Calls `draw` inside an animation frame whenever the store has changed, at most every
 * 50 ms, and otherwise every 250–300 ms. A 20 Hz timer decides; frames are requested only
 * when something will be drawn, so an idle page does not keep the 60 Hz frame pipeline busy.
 */
export function startRedrawLoop(store: LiveStore, draw: () => void): RedrawLoop {
  let drawnVersion = -1;
  let drawnAt = Number.NEGATIVE_INFINITY;
  let frame = 0;

  const check = () => {
    if (frame !== 0) return;
    const now = performance.now();
    const since = now - drawnAt;
    // Timed from the tick that asked for the frame, with slack for timer jitter: timing
    // from the frame itself would skip every other tick and halve the rate.
    const changed = store.version !== drawnVersion;
    if ((changed && since >= MIN_INTERVAL_MS - TICK_SLACK_MS) || since >= IDLE_INTERVAL_MS) {
      drawnAt = now;
      frame = requestAnimationFrame(() => {
        frame = 0;
        drawnVersion = store.version;
        draw();
      });
    }
  };

  check();
  const timer = setInterval(check, MIN_INTERVAL_MS);
  return {
    invalidate: () => {
      drawnVersion = -1;
      drawnAt = Number.NEGATIVE_INFINITY;
      check();
    },
    stop: () => {
      clearInterval(timer);
      if (frame !== 0) cancelAnimationFrame(frame);
    },
  };
}
