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

/** Unix seconds → local "YYYY-MM-DD HH:MM:SS", or a dash. */
export function formatTimestamp(unixS: number | null): string {
  if (unixS === null || !Number.isFinite(unixS)) return DASH;
  const d = new Date(unixS * 1000);
  const date = `${d.getFullYear()}-${pad2(d.getMonth() + 1)}-${pad2(d.getDate())}`;
  const time = `${pad2(d.getHours())}:${pad2(d.getMinutes())}:${pad2(d.getSeconds())}`;
  return `${date} ${time}`;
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
