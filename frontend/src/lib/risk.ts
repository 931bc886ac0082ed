/**
 * Risk value of a signed PET, as the solver computes it (solver/risk.py, METHOD.md "Risk"):
 * r(ψ) = 1 − (ψ² + (m − n)ψ)/(m n), clipped to [0, 1]. ψ is the signed PET in s (> 0: the
 * VUT passes first); r is 1 at ψ = (n − m)/2 and 0 at ψ = −m, ψ = n and beyond.
 */

import type { components } from "../api/schema.gen";

/** The style knobs m and n (s) as the API gives them (solver/risk.py is their one home). */
export type RiskShape = components["schemas"]["RiskShapeOut"];

/** Risk above which a conflict counts as severe (paper Sec. V: r = 0.85 at |ψ| = 2.32 s). */
export const SEVERE_RISK = 0.85;

/** How charts shade the severe band of ψ. */
export const SEVERE_FILL = "rgba(224, 49, 49, 0.12)";

/** m and n come from the API (a scenario's or a campaign's {@link RiskShape}), never a copy. */
export function riskValue(psiS: number, mS: number, nS: number): number {
  if (!(mS > 0 && nS > 0)) throw new RangeError(`risk knobs must be positive: m=${mS}, n=${nS}`);
  const r = 1 - (psiS * psiS + (mS - nS) * psiS) / (mS * nS);
  return Math.min(1, Math.max(0, r));
}

/** The ψ interval (s) in which r(ψ) > `risk`: the roots of r(ψ) = risk. */
export function riskBand(risk: number, mS: number, nS: number): [number, number] {
  // ψ² + (m − n)ψ − (1 − risk)·m n = 0
  const b = mS - nS;
  const c = -(1 - risk) * mS * nS;
  const d = Math.sqrt(b * b - 4 * c);
  return [(-b - d) / 2, (-b + d) / 2];
}

export type RiskLevel = "none" | "low" | "elevated" | "severe";

export function riskLevel(r: number | null): RiskLevel {
  if (r === null || !Number.isFinite(r)) return "none";
  if (r > SEVERE_RISK) return "severe";
  if (r > 0.5) return "elevated";
  return "low";
}
