import { afterEach, beforeEach, describe, expect, it, vi } from "vitest";
import { onDemandLoop, startRedrawLoop } from "./redrawLoop";
import { LiveStore } from "./store";

const change = (store: LiveStore) => store.ingest({ type: "queue" });

describe("startRedrawLoop", () => {
  beforeEach(() => {
    vi.useFakeTimers({
      toFake: [
        "setTimeout",
        "clearTimeout",
        "setInterval",
        "clearInterval",
        "requestAnimationFrame",
        "cancelAnimationFrame",
        "performance",
      ],
    });
  });
  afterEach(() => {
    vi.useRealTimers();
  });

  it("draws on change at most every ~50 ms and otherwise every 250 ms", () => {
    const store = new LiveStore();
    const draw = vi.fn();
    const loop = startRedrawLoop(store, draw);
    vi.advanceTimersByTime(20);
    expect(draw).toHaveBeenCalledTimes(1); // the first frame

    // Nothing changes: only the idle redraw, every 250–300 ms.
    vi.advanceTimersByTime(1000);
    expect(draw.mock.calls.length).toBeGreaterThanOrEqual(4);
    expect(draw.mock.calls.length).toBeLessThanOrEqual(5);

    // A change every 5 ms for a second: bounded to about 20 draws, not 200.
    draw.mockClear();
    for (let i = 0; i < 200; i++) {
      change(store);
      vi.advanceTimersByTime(5);
    }
    expect(draw.mock.calls.length).toBeGreaterThanOrEqual(18);
    expect(draw.mock.calls.length).toBeLessThanOrEqual(22);

    loop.stop();
    draw.mockClear();
    change(store);
    vi.advanceTimersByTime(1000);
    expect(draw).not.toHaveBeenCalled();
  });

  it("paints a change in the next frame once the last draw is old enough", () => {
    const store = new LiveStore();
    const draw = vi.fn();
    const loop = startRedrawLoop(store, draw);
    vi.advanceTimersByTime(100);
    draw.mockClear();
    change(store);
    vi.advanceTimersByTime(17); // one 60 Hz frame
    expect(draw).toHaveBeenCalledTimes(1);
    loop.stop();
  });

  it("draws promptly after invalidate", () => {
    const store = new LiveStore();
    const draw = vi.fn();
    const loop = startRedrawLoop(store, draw);
    vi.advanceTimersByTime(20);
    draw.mockClear();
    loop.invalidate();
    vi.advanceTimersByTime(20);
    expect(draw).toHaveBeenCalledTimes(1);
    loop.stop();
  });
});

describe("onDemandLoop", () => {
  beforeEach(() => {
    vi.useFakeTimers({ toFake: ["requestAnimationFrame", "cancelAnimationFrame"] });
  });
  afterEach(() => {
    vi.useRealTimers();
  });

  it("draws once, then once per burst of invalidations", () => {
    const draw = vi.fn();
    const loop = onDemandLoop(draw);
    vi.advanceTimersByTime(20);
    expect(draw).toHaveBeenCalledTimes(1);
    loop.invalidate();
    loop.invalidate();
    vi.advanceTimersByTime(20);
    expect(draw).toHaveBeenCalledTimes(2);
    vi.advanceTimersByTime(200);
    expect(draw).toHaveBeenCalledTimes(2);
    loop.stop();
  });
});
