import type { RunResult } from "../api/types";

export const DASH = "—";

/** "PET 2.41 s" for a run result, "PET —" when there is no measured PET. */
export function formatPet(result: RunResult | null): string {
  const pet = result?.min_pet_s;
  if (pet === null || pet === undefined || !Number.isFinite(pet)) return `PET ${DASH}`;
  return `PET ${pet.toFixed(2)} s`;
}

/** Seconds with a fixed number of decimals and unit, or a dash for missing values. */
export function formatSeconds(s: number | null | undefined, decimals = 2): string {
  if (s === null || s === undefined || !Number.isFinite(s)) return DASH;
  return `${s.toFixed(decimals)} s`;
}

function pad2(n: number): string {
  return n.toString().padStart(2, "0");
}

/*
 * One time format in every table, chart and log: the operator's local time zone, 24 h (a track
 * runs on the 24 h clock; "6:45:30 PM" beside "18:45:30" is two formats for one instant), the
 * date as YYYY-MM-DD so that it sorts and reads the same in every locale.
 */

/** Unix seconds → local "HH:MM:SS" (24 h), with `.mmm` when `millis`; or a dash. */
export function formatClock(unixS: number | null | undefined, millis = false): string {
  if (unixS === null || unixS === undefined || !Number.isFinite(unixS)) return DASH;
  const d = new Date(unixS * 1000);
  const time = `${pad2(d.getHours())}:${pad2(d.getMinutes())}:${pad2(d.getSeconds())}`;
  return millis ? `${time}.${d.getMilliseconds().toString().padStart(3, "0")}` : time;
}

/** Unix seconds → local "YYYY-MM-DD". */
export function formatDate(unixS: number | null | undefined): string {
  if (unixS === null || unixS === undefined || !Number.isFinite(unixS)) return DASH;
  const d = new Date(unixS * 1000);
  return `${d.getFullYear()}-${pad2(d.getMonth() + 1)}-${pad2(d.getDate())}`;
}

/** Unix seconds → local "YYYY-MM-DD HH:MM:SS" (24 h; `.mmm` when `millis`), or a dash. */
export function formatTimestamp(unixS: number | null | undefined, millis = false): string {
  if (unixS === null || unixS === undefined || !Number.isFinite(unixS)) return DASH;
  return `${formatDate(unixS)} ${formatClock(unixS, millis)}`;
}

/**
 * A run's validity in the one wording every page uses: "valid", or "invalid: " and every
 * reason; a dash when it is not known.
 */
export function formatValidity(
  valid: boolean | null | undefined,
  reasons: readonly (string | null | undefined)[] = [],
): string {
  if (valid === null || valid === undefined) return DASH;
  if (valid) return "valid";
  const given = reasons.filter((r): r is string => typeof r === "string" && r.length > 0);
  return `invalid: ${given.length > 0 ? given.join("; ") : "no reason given"}`;
}

/** Concrete parameter values as "name=value, …", or a dash when the backend chose them all. */
export function formatParams(params: Record<string, number> | null | undefined): string {
  const entries = Object.entries(params ?? {});
  if (entries.length === 0) return DASH;
  return entries.map(([k, v]) => `${k}=${Number.isFinite(v) ? +v.toFixed(3) : v}`).join(", ");
}

/** A number with a fixed number of decimals and an optional unit, or a dash when missing. */
export function formatValue(v: number | null | undefined, decimals = 2, unit = ""): string {
  if (v === null || v === undefined || !Number.isFinite(v)) return DASH;
  return unit ? `${v.toFixed(decimals)} ${unit}` : v.toFixed(decimals);
}

/** A share as "12.5 %", or a dash. */
export function formatPercent(share: number | null | undefined, decimals = 1): string {
  if (share === null || share === undefined || !Number.isFinite(share)) return DASH;
  return `${(share * 100).toFixed(decimals)} %`;
}
