// @vitest-environment node
import { describe, expect, it } from "vitest";
import type { TelemetrySeries } from "../api/types";
import {
  coverage,
  FIRST_SAMPLE_LEAD_S,
  indexAtOrBefore,
  plannerAt,
  poseAt,
  poseToShow,
  replaySpan,
} from "./replay";

function series(ts: number[], extra: Partial<TelemetrySeries> = {}): TelemetrySeries {
  return {
    t: ts,
    x: ts.map((t) => t * 2),
    y: ts.map(() => 1),
    yaw_rad: ts.map(() => 0),
    speed_mps: ts.map((t) => t),
    accel_mps2: ts.map(() => 0),
    t_recv: ts.map((t) => t + 0.01),
    ...extra,
  };
}

describe("indexAtOrBefore", () => {
  it.each([
    [-1, -1],
    [0, 0],
    [0.05, 0],
    [0.1, 1],
    [10, 2],
  ])("t=%s → %s", (t, i) => {
    expect(indexAtOrBefore([0, 0.1, 0.2], t)).toBe(i);
  });

  it("is -1 on no samples", () => {
    expect(indexAtOrBefore([], 3)).toBe(-1);
  });
});

describe("poseAt", () => {
  const s = series([10, 10.05, 10.1, 12]);

  it("is null before the first sample", () => {
    expect(poseAt(s, 9.9)).toBeNull();
  });

  it("interpolates between close samples", () => {
    const p = poseAt(s, 10.025);
    expect(p?.x).toBeCloseTo(20.05);
    expect(p?.speed_mps).toBeCloseTo(10.025);
    expect(p?.age_s).toBe(0);
  });

  it("does not bridge a hole: shows the last sample with its age", () => {
    const p = poseAt(s, 11);
    expect(p?.x).toBeCloseTo(20.2);
    expect(p?.age_s).toBeCloseTo(0.9);
  });

  it("holds the last sample after the end, ageing", () => {
    expect(poseAt(s, 12.5)?.age_s).toBeCloseTo(0.5);
  });

  it("turns the short way across ±π", () => {
    const w = series([0, 0.1], { yaw_rad: [3.1, -3.1] });
    const yaw = poseAt(w, 0.05)?.yaw_rad ?? 0;
    expect(Math.abs(Math.abs(yaw) - Math.PI)).toBeLessThan(0.01);
  });
});

describe("poseToShow", () => {
  it("shows a participant at its first sample just before it: the replay's first frame", () => {
    const s = series([10, 10.05]);
    expect(poseToShow(s, 9.98)?.x).toBe(20);
    expect(poseToShow(s, 9.98)?.age_s).toBe(0);
    expect(poseToShow(s, 10 - FIRST_SAMPLE_LEAD_S - 0.1)).toBeNull();
    expect(poseToShow(s, 10.025)?.x).toBeCloseTo(20.05);
  });
});

describe("replaySpan and coverage", () => {
  it("uses the run's start and end, else the samples", () => {
    const tel = { run_id: 1, t_start: 5, t_end: 9, participants: { a: series([6, 7]) } };
    expect(replaySpan(tel)).toEqual([5, 9]);
    expect(replaySpan({ ...tel, t_start: null, t_end: null })).toEqual([6, 7]);
    expect(replaySpan({ ...tel, t_start: null, t_end: null, participants: {} })).toBeNull();
  });

  it("reports the longest hole", () => {
    const tel = { run_id: 1, t_start: 0, t_end: 3, participants: { a: series([0, 0.05, 1.05]) } };
    expect(coverage(tel).a?.samples).toBe(3);
    expect(coverage(tel).a?.maxGapS).toBeCloseTo(1);
  });
});

describe("plannerAt", () => {
  const series = {
    t: [10, 10.1, 10.2],
    predicted_pet_s: [2.5, null, 2.1],
    predicted_psi_s: [-2.5, null, -2.1],
    strategy: ["yield", "yield", "rush"],
    cycle_ms: [5, 6, 7],
    plan_xy: [[[0, 0] as [number, number]], [], [[1, 1] as [number, number]]],
  };

  it("is the latest frame at or before the time", () => {
    expect(plannerAt(series, 10.15, 1)).toEqual({
      t: 10.1,
      predicted_psi_s: null,
      strategy: "yield",
      plan: [],
    });
    expect(plannerAt(series, 10.2, 1)?.strategy).toBe("rush");
    expect(plannerAt(series, 10.05, 1)?.predicted_psi_s).toBe(-2.5);
  });

  it("carries nothing forward before the planner started or after it fell silent", () => {
    expect(plannerAt(series, 9.9, 1)).toBeNull();
    expect(plannerAt(series, 11.3, 1)).toBeNull();
  });
});
