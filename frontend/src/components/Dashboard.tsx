import { useCallback, useEffect, useMemo, useState } from "react";
import { type ApiClient, errorText } from "../api/client";
import { LiveConnection, liveUrl } from "../api/live";
import type { CreateRunRequest, ScenarioMap } from "../api/types";
import { usePolling } from "../lib/hooks";
import type { RunAction } from "../lib/runActions";
import { ParticipantColours } from "../live/drawMap";
import type { LiveStore } from "../live/store";
import { FieldPanel } from "./FieldPanel";
import { LiveMap } from "./LiveMap";
import { PlannerReadout } from "./PlannerReadout";
import { QueuePanel } from "./QueuePanel";
import { RunsHistory } from "./RunsHistory";
import { SchedulePanel } from "./SchedulePanel";
import { SpeedChart } from "./SpeedChart";

interface Props {
  api: ApiClient;
  store: LiveStore;
  token: string;
  /** Local unix seconds, advanced by the app's ticker. */
  now: number;
  onAuthFailure: () => void;
}

const QUEUE_POLL_MS = 1000;
const RUNS_POLL_MS = 5000;
const SCENARIOS_POLL_MS = 60_000;
/** Field status is fetched over HTTP only while the stream has not delivered it lately. */
const FIELD_POLL_MS = 2000;
const MAP_RETRY_MS = 5000;

function useScenarioMap(api: ApiClient, key: string | null) {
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

export function Dashboard({ api, store, token, now, onAuthFailure }: Props) {
  useEffect(() => {
    const conn = new LiveConnection({
      url: liveUrl(window.location, token),
      onMessage: (m) => store.ingest(m),
      onSocketState: (s) => store.setSocketState(s),
      onAuthFailure,
    });
    conn.start();
    return () => conn.stop();
  }, [store, token, onAuthFailure]);

  useEffect(() => {
    const poll = () => {
      if (store.field && store.now() - store.field.receivedAt < FIELD_POLL_MS / 1000) return;
      api.field().then(
        (f) => store.setField(f),
        () => {}, // the header shows the status as old; the next poll retries
      );
    };
    poll();
    const id = setInterval(poll, FIELD_POLL_MS);
    return () => clearInterval(id);
  }, [api, store]);

  const scenarios = usePolling(
    useCallback(() => api.scenarios(), [api]),
    SCENARIOS_POLL_MS,
  );
  const queue = usePolling(
    useCallback(() => api.queue(), [api]),
    QUEUE_POLL_MS,
  );
  const runs = usePolling(
    useCallback(() => api.runs(50), [api]),
    RUNS_POLL_MS,
  );
  const refreshQueue = queue.refresh;
  const refreshRuns = runs.refresh;
  useEffect(
    () =>
      store.onRun(() => {
        refreshQueue();
        refreshRuns();
      }),
    [store, refreshQueue, refreshRuns],
  );

  const [selectedKey, setSelectedKey] = useState<string | null>(null);
  const firstKey = scenarios.data?.[0]?.key ?? null;
  useEffect(() => {
    if (selectedKey === null && firstKey !== null) setSelectedKey(firstKey);
  }, [selectedKey, firstKey]);

  const activeRunId = store.field?.value.active_run_id ?? null;
  const activeRun = queue.data?.find((r) => r.id === activeRunId) ?? null;
  const mapKey = activeRun?.scenario_key ?? selectedKey;
  const { map, error: mapError } = useScenarioMap(api, mapKey);
  const colours = useMemo(() => new ParticipantColours(), []);

  const schedule = useCallback(
    async (req: CreateRunRequest) => {
      const run = await api.createRun(req);
      refreshQueue();
      refreshRuns();
      return run;
    },
    [api, refreshQueue, refreshRuns],
  );
  const act = useCallback(
    async (id: number, action: RunAction) => {
      await api.runAction(id, action);
      refreshQueue();
      refreshRuns();
    },
    [api, refreshQueue, refreshRuns],
  );

  return (
    <main className="dashboard">
      <div className="col-left">
        <FieldPanel field={store.field} now={now} />
        <QueuePanel runs={queue.data} error={queue.error} onAction={act} />
        <SchedulePanel
          scenarios={scenarios.data}
          selectedKey={selectedKey}
          onSelect={setSelectedKey}
          onSchedule={schedule}
        />
      </div>
      <section className="panel col-live" aria-label="Live run">
        <h2>
          Live {activeRunId !== null ? `— run #${activeRunId}` : "— no active run"}
          {mapKey ? <span className="muted"> ({mapKey})</span> : null}
        </h2>
        <PlannerReadout planner={store.planner} now={now} />
        {mapError && <p className="error">Map not loaded: {mapError}</p>}
        <LiveMap store={store} map={map} colours={colours} />
        <SpeedChart store={store} colours={colours} />
      </section>
      <div className="col-bottom">
        <RunsHistory runs={runs.data} error={runs.error} />
      </div>
    </main>
  );
}
