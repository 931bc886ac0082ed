import { afterEach, beforeEach, describe, expect, it, vi } from "vitest";
import { startRedrawLoop } from "./redrawLoop";
import { LiveStore } from "./store";

describe("startRedrawLoop", () => {
  beforeEach(() => {
    vi.useFakeTimers({
      toFake: [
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

  it("draws on change at most every 50 ms and otherwise every 250 ms", () => {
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
      store.version += 1;
      vi.advanceTimersByTime(5);
    }
    expect(draw.mock.calls.length).toBeGreaterThanOrEqual(18);
    expect(draw.mock.calls.length).toBeLessThanOrEqual(21);

    loop.stop();
    draw.mockClear();
    store.version += 1;
    vi.advanceTimersByTime(1000);
    expect(draw).not.toHaveBeenCalled();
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
