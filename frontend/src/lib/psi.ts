import type { Run, Scenario } from "../api/types";

/** The scenario parameter that carries ψ* (engine/runner.py TARGET_PET_PARAMETER). */
export const TARGET_PET_PARAMETER = "target_pet_s";

/**
 * The signed PET ψ* the game is asked for in this run (s), or null for a method that is not
 * the game. A run without the parameter gets the scenario's default, as the worker does.
 */
export function requestedPet(run: Run | null, scenario: Scenario | null): number | null {
  if (run?.method !== "troublemaker") return null;
  const own = run.params[TARGET_PET_PARAMETER];
  if (own !== undefined) return own;
  return scenario?.parameters.find((p) => p.name === TARGET_PET_PARAMETER)?.default ?? null;
}

/**
 * The ψ the game was told when the run started, if a campaign's calibration moved it off ψ*
 * (docs/method.md §9): the planner's predicted PET converges on this, not on ψ*. Null otherwise.
 */
export function commandedPet(run: Run | null, requested: number | null): number | null {
  const command = run?.psi_command_s ?? null;
  if (command === null || requested === null) return null;
  return Math.abs(command - requested) >= 0.005 ? command : null;
}

/**
 * A PET axis symmetric around 0, so the sign (who passes first) reads at a glance: at least
 * ±6 s, in whole seconds, with room beyond the largest finite |ψ| of `values`.
 */
export function symmetricPetRange(values: readonly (number | null)[]): [number, number] {
  const finite = values.filter((v): v is number => v !== null && Number.isFinite(v));
  const m = Math.max(6, Math.ceil(Math.max(0, ...finite.map(Math.abs)) + 0.5));
  return [-m, m];
}

/**
 * The sign of ψ in words (METHOD.md: ψ > 0 when the VUT passes first): "VUT first by 1.20 s",
 * "target first by 2.00 s"; a dash without a value.
 */
export function whoFirst(psiS: number | null | undefined, decimals = 2): string {
  if (psiS === null || psiS === undefined || !Number.isFinite(psiS)) return "—";
  const by = Math.abs(psiS).toFixed(decimals);
  if (Number(by) === 0) return "both at once";
  return `${psiS > 0 ? "VUT" : "target"} first by ${by} s`;
}

/** A signed ψ with its sign spelled out: "−2.00 s (target first by 2.00 s)", or a dash. */
export function formatPsi(psiS: number | null | undefined, decimals = 2): string {
  if (psiS === null || psiS === undefined || !Number.isFinite(psiS)) return "—";
  return `${psiS.toFixed(decimals)} s (${whoFirst(psiS, decimals)})`;
}
