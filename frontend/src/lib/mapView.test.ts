// @vitest-environment node
import { describe, expect, it } from "vitest";
import {
  DEFAULT_FRAME,
  frameAround,
  frameOfBounds,
  MAX_HALF_M,
  MIN_HALF_M,
  PARTICIPANT_MARGIN_M,
  panBy,
  REFRAME_SLACK,
  toCanvas,
  toWorld,
  viewOf,
  wheelFactor,
  zoomAt,
} from "./mapView";

describe("frames: zoom and pan", () => {
  it("frames the intersection box ±35 m by default, in the shorter canvas side", () => {
    const v = viewOf(DEFAULT_FRAME, 700, 500);
    expect(toCanvas(v, 0, 0)).toEqual([350, 250]);
    expect(toCanvas(v, 0, 35)[1]).toBeCloseTo(0);
    expect(toCanvas(v, 0, -35)[1]).toBeCloseTo(500);
  });

  it("keeps the point under the cursor fixed while zooming", () => {
    const before = viewOf(DEFAULT_FRAME, 400, 400);
    const at = toWorld(before, 300, 120);
    const zoomed = zoomAt(DEFAULT_FRAME, 400, 400, 300, 120, 2);
    expect(zoomed.halfM).toBeCloseTo(17.5);
    const after = viewOf(zoomed, 400, 400);
    const [px, py] = toCanvas(after, at[0], at[1]);
    expect(px).toBeCloseTo(300);
    expect(py).toBeCloseTo(120);
  });

  it("clamps the zoom", () => {
    expect(zoomAt(DEFAULT_FRAME, 400, 400, 200, 200, 1000).halfM).toBe(MIN_HALF_M);
    expect(zoomAt(DEFAULT_FRAME, 400, 400, 200, 200, 1e-4).halfM).toBe(MAX_HALF_M);
  });

  it("moves the map with the pointer when dragging", () => {
    const f = panBy(DEFAULT_FRAME, 400, 400, 40, -20);
    // 400 px for 70 m: 40 px right = the map moves 7 m east under the pointer.
    expect(f.cx).toBeCloseTo(-7);
    expect(f.cy).toBeCloseTo(-3.5);
    const v = viewOf(f, 400, 400);
    expect(toCanvas(v, 0, 0)).toEqual([240, 180]);
  });

  it("converts back and forth", () => {
    const v = viewOf({ cx: 10, cy: -5, halfM: 20 }, 300, 200);
    const [x, y] = toWorld(v, ...toCanvas(v, 3, 4));
    expect(x).toBeCloseTo(3);
    expect(y).toBeCloseTo(4);
  });

  it("frames whole bounds and zooms in on a wheel-up", () => {
    expect(frameOfBounds({ xmin: -90, xmax: 90, ymin: -50, ymax: 50 })).toEqual({
      cx: 0,
      cy: 0,
      halfM: 90,
    });
    expect(wheelFactor(-100, 0)).toBeGreaterThan(1);
    expect(wheelFactor(100, 0)).toBeLessThan(1);
    expect(wheelFactor(3, 1)).toBeCloseTo(wheelFactor(48, 0));
  });
});

describe("frameAround: every participant in view by default", () => {
  it("is the intersection box (a little more) while everyone is inside it", () => {
    const f = frameAround([[0, -10]], null);
    expect(f.halfM).toBeCloseTo(35 * REFRAME_SLACK);
    expect(f.cx).toBeCloseTo(0);
  });

  it("takes in a VUT far down its approach, with room around it", () => {
    const f = frameAround(
      [
        [1.7, -90],
        [-1.7, 30],
      ],
      null,
    );
    const view = viewOf(f, 600, 400);
    const [px, py] = toCanvas(view, 1.7, -90 - PARTICIPANT_MARGIN_M);
    expect(px).toBeGreaterThan(0);
    expect(py).toBeLessThanOrEqual(400);
    // The conflict area stays in view too.
    const [, oy] = toCanvas(view, 0, 35);
    expect(oy).toBeGreaterThanOrEqual(0);
  });

  it("keeps the view while it still fits, and zooms in once it is more than twice too wide", () => {
    const far = frameAround([[0, -120]], null);
    expect(frameAround([[0, -110]], far)).toBe(far);
    const near = frameAround([[0, -10]], far);
    expect(near).not.toBe(far);
    expect(near.halfM).toBeLessThan(far.halfM / 2);
  });
});
