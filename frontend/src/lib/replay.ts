/**
 * Reading a run's persisted telemetry at an arbitrary time, for the replay's scrub slider.
 * Samples are the participants' own (20 Hz, sender clock); between two samples closer than
 * {@link REPLAY_MAX_GAP_S} the pose is interpolated, across a longer hole it is not: the last
 * sample is shown with its age, as the live view shows a silent participant.
 */
import type { PlannerSeries, Point, RunTelemetry, TelemetrySeries } from "../api/types";

/** Two samples further apart than this are a hole in the record, not something to bridge. */
export const REPLAY_MAX_GAP_S = 0.5;

export interface ReplayPose {
  t: number;
  x: number;
  y: number;
  yaw_rad: number;
  speed_mps: number;
  accel_mps2: number;
  /** Seconds since the sample shown, when there was no sample to interpolate to; else 0. */
  age_s: number;
}

/** Index of the last sample at or before `t` (binary search), −1 if `t` is before the first. */
export function indexAtOrBefore(ts: readonly number[], t: number): number {
  let lo = 0;
  let hi = ts.length - 1;
  let found = -1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if ((ts[mid] as number) <= t) {
      found = mid;
      lo = mid + 1;
    } else {
      hi = mid - 1;
    }
  }
  return found;
}

function lerp(a: number, b: number, f: number): number {
  return a + (b - a) * f;
}

/** Interpolates an angle the short way round (yaw wraps at ±π). */
function lerpAngle(a: number, b: number, f: number): number {
  let d = b - a;
  while (d > Math.PI) d -= 2 * Math.PI;
  while (d < -Math.PI) d += 2 * Math.PI;
  return a + d * f;
}

/** The participant's pose at time `t`, or null before its first sample. */
export function poseAt(s: TelemetrySeries, t: number): ReplayPose | null {
  const i = indexAtOrBefore(s.t, t);
  if (i < 0) return null;
  const at = (k: number): ReplayPose => ({
    t: s.t[k] as number,
    x: s.x[k] as number,
    y: s.y[k] as number,
    yaw_rad: s.yaw_rad[k] as number,
    speed_mps: s.speed_mps[k] as number,
    accel_mps2: s.accel_mps2[k] as number,
    age_s: t - (s.t[k] as number),
  });
  const a = at(i);
  if (i + 1 >= s.t.length) return a;
  const b = at(i + 1);
  const gap = b.t - a.t;
  if (gap > REPLAY_MAX_GAP_S || gap <= 0) return a;
  const f = (t - a.t) / gap;
  return {
    t,
    x: lerp(a.x, b.x, f),
    y: lerp(a.y, b.y, f),
    yaw_rad: lerpAngle(a.yaw_rad, b.yaw_rad, f),
    speed_mps: lerp(a.speed_mps, b.speed_mps, f),
    accel_mps2: lerp(a.accel_mps2, b.accel_mps2, f),
    age_s: 0,
  };
}

/** How far ahead of `t` a participant's first sample may be and still show at `t`, s. */
export const FIRST_SAMPLE_LEAD_S = 1;

/**
 * The pose to draw at `t`: {@link poseAt}, or, just before a participant's first sample (the
 * run's start precedes its first recorded state by up to a cycle), that first sample: the
 * replay's first frame shows everyone where they started. Null before that.
 */
export function poseToShow(s: TelemetrySeries, t: number): ReplayPose | null {
  const pose = poseAt(s, t);
  if (pose !== null || s.t.length === 0) return pose;
  const first = s.t[0] as number;
  if (first - t > FIRST_SAMPLE_LEAD_S) return null;
  const p = poseAt(s, first);
  return p === null ? null : { ...p, t, age_s: 0 };
}

/** The time span to scrub over: the run's start and end, else the samples' extent. */
export function replaySpan(tel: RunTelemetry): [number, number] | null {
  let lo = Number.POSITIVE_INFINITY;
  let hi = Number.NEGATIVE_INFINITY;
  for (const s of Object.values(tel.participants)) {
    if (s.t.length === 0) continue;
    lo = Math.min(lo, s.t[0] as number);
    hi = Math.max(hi, s.t[s.t.length - 1] as number);
  }
  const start = tel.t_start ?? (Number.isFinite(lo) ? lo : null);
  const end = tel.t_end ?? (Number.isFinite(hi) ? hi : null);
  if (start === null || end === null || end < start) return null;
  return [start, end];
}

/** Samples per participant, and the longest hole in each (s): how complete the record is. */
export function coverage(tel: RunTelemetry): Record<string, { samples: number; maxGapS: number }> {
  const out: Record<string, { samples: number; maxGapS: number }> = {};
  for (const [pid, s] of Object.entries(tel.participants)) {
    let maxGapS = 0;
    for (let i = 1; i < s.t.length; i++) {
      maxGapS = Math.max(maxGapS, (s.t[i] as number) - (s.t[i - 1] as number));
    }
    out[pid] = { samples: s.t.length, maxGapS };
  }
  return out;
}

/** One planner frame of a run, as the replay shows it. */
export interface PlannerFrame {
  t: number;
  /** The predicted signed PET ψ (s; > 0: the VUT first). */
  predicted_psi_s: number | null;
  strategy: string | null;
  plan: Point[];
}

/**
 * The planner's latest frame at or before `t`, or null when there is none within `maxAgeS`
 * (the planner was not running then: nothing is carried forward).
 */
export function plannerAt(s: PlannerSeries, t: number, maxAgeS: number): PlannerFrame | null {
  const i = indexAtOrBefore(s.t, t);
  if (i < 0 || t - (s.t[i] as number) > maxAgeS) return null;
  return {
    t: s.t[i] as number,
    predicted_psi_s: s.predicted_psi_s?.[i] ?? null,
    strategy: s.strategy[i] ?? null,
    plan: s.plan_xy[i] ?? [],
  };
}
