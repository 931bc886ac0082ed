import { useCallback } from "react";
import type { ApiClient } from "../api/client";
import type { Scenario } from "../api/types";
import type { Choice } from "../components/SelectField";
import { type Polled, usePolling } from "./hooks";

/** The backend's scenarios rarely change: a minute between polls. */
export const SCENARIOS_POLL_MS = 60_000;

/** The backend's logical scenarios, polled. */
export function useScenarios(api: ApiClient): Polled<Scenario[]> {
  return usePolling(
    useCallback(() => api.scenarios(), [api]),
    SCENARIOS_POLL_MS,
  );
}

/** The scenarios as select choices: the key, labelled with the name. */
export function scenarioChoices(scenarios: readonly Scenario[] | null): Choice[] {
  return (scenarios ?? []).map((s) => ({ value: s.key, label: s.name }));
}

/** Every method some scenario offers, once each, in the order first offered. */
export function allMethods(scenarios: readonly Scenario[] | null): string[] {
  return [...new Set((scenarios ?? []).flatMap((s) => s.methods))];
}
