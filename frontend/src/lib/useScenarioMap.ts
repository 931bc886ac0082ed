import { useEffect, useState } from "react";
import { type ApiClient, errorText } from "../api/client";
import type { ScenarioMap } from "../api/types";

const MAP_RETRY_MS = 5000;

/** The map of scenario `key`, fetched once and kept; retried while the backend refuses. */
export function useScenarioMap(api: ApiClient, key: string | null) {
  const [maps, setMaps] = useState<Record<string, ScenarioMap>>({});
  const [error, setError] = useState<string | null>(null);
  const have = key !== null && key in maps;

  useEffect(() => {
    if (key === null || have) return;
    let alive = true;
    let retry: ReturnType<typeof setTimeout> | undefined;
    const load = () => {
      api.scenarioMap(key).then(
        (m) => {
          if (!alive) return;
          setMaps((prev) => ({ ...prev, [key]: m }));
          setError(null);
        },
        (e) => {
          if (!alive) return;
          setError(errorText(e));
          retry = setTimeout(load, MAP_RETRY_MS);
        },
      );
    };
    load();
    return () => {
      alive = false;
      clearTimeout(retry);
    };
  }, [api, key, have]);

  return { map: key === null ? null : (maps[key] ?? null), error };
}
