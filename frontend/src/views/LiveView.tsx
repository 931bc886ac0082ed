import { useCallback, useEffect, useMemo, useState } from "react";
import type { ApiClient } from "../api/client";
import type { CreateRunRequest, Run } from "../api/types";
import { FieldPanel } from "../components/FieldPanel";
import { LiveControls } from "../components/LiveControls";
import { LiveMap } from "../components/LiveMap";
import { PetChart } from "../components/PetChart";
import { PlannerReadout } from "../components/PlannerReadout";
import { QueuePanel } from "../components/QueuePanel";
import { RunsHistory } from "../components/RunsHistory";
import { SchedulePanel } from "../components/SchedulePanel";
import { SpeedChart } from "../components/SpeedChart";
import { usePolling } from "../lib/hooks";
import { withPushed } from "../lib/latestRun";
import { nextStep } from "../lib/nextStep";
import { commandedPet, requestedPet } from "../lib/psi";
import type { RunAction } from "../lib/runActions";
import { useScenarios } from "../lib/scenarios";
import { useScenarioMap } from "../lib/useScenarioMap";
import { ParticipantColours } from "../live/drawMap";
import type { PaintLagProbe } from "../live/paintLag";
import type { LiveStore } from "../live/store";

interface Props {
  api: ApiClient;
  store: LiveStore;
  probe?: PaintLagProbe;
  userRole: string;
  /** Local unix seconds, advanced by the app's ticker. */
  now: number;
}

const RECENT_RUNS = 20;

/**
 * Where operators spend the track day: the field's health, the queue, scheduling, and the
 * live run (map, charts, planner, controls), with the latest runs below.
 */
export function LiveView({ api, store, probe, userRole, now }: Props) {
  const scenarios = useScenarios(api);
  // Not polled: every change of a run comes as a run frame (and a queue frame) on the live
  // socket, and both are fetched again whenever the socket (re)opens, for what it missed.
  const queue = usePolling(
    useCallback(() => api.queue(), [api]),
    null,
  );
  const runs = usePolling(
    useCallback(() => api.runs({ limit: RECENT_RUNS }), [api]),
    null,
  );
  const refreshQueue = queue.refresh;
  const refreshRuns = runs.refresh;
  const refresh = useCallback(() => {
    refreshQueue();
    refreshRuns();
  }, [refreshQueue, refreshRuns]);
  // The runs the stream pushed, so that a list fetched before a run ended cannot undo it.
  const [pushed, setPushed] = useState<ReadonlyMap<number, Run>>(new Map());
  useEffect(
    () =>
      store.onRun((run) => {
        setPushed((m) => new Map(m).set(run.id, run));
        refresh();
      }),
    [store, refresh],
  );
  const latestRuns = useMemo(() => withPushed(runs.data, pushed), [runs.data, pushed]);
  useEffect(() => store.onQueue(refreshQueue), [store, refreshQueue]);
  useEffect(() => store.onOpen(refresh), [store, refresh]);

  const [selectedKey, setSelectedKey] = useState<string | null>(null);
  const firstKey = scenarios.data?.[0]?.key ?? null;
  useEffect(() => {
    if (selectedKey === null && firstKey !== null) setSelectedKey(firstKey);
  }, [selectedKey, firstKey]);

  const field = store.field?.value ?? null;
  const activeRunId = field?.active_run_id ?? null;
  const activeRun = queue.data?.find((r) => r.id === activeRunId) ?? null;
  const mapKey = activeRun?.scenario_key ?? selectedKey;
  const { map, error: mapError } = useScenarioMap(api, mapKey);
  const activeScenario = scenarios.data?.find((s) => s.key === activeRun?.scenario_key) ?? null;
  const targetPetS = requestedPet(activeRun, activeScenario);
  // The running run's scenario, else the one picked: its m and n give the risk shown.
  const shownScenario = scenarios.data?.find((s) => s.key === mapKey) ?? null;
  const commandPetS = commandedPet(activeRun, targetPetS);
  const colours = useMemo(() => new ParticipantColours(), []);
  const step = nextStep(field, activeRun, queue.data, userRole);

  const schedule = useCallback(
    async (req: CreateRunRequest) => {
      const run = await api.createRun(req);
      refresh();
      return run;
    },
    [api, refresh],
  );
  const act = useCallback(
    async (id: number, action: RunAction) => {
      await api.runAction(id, action);
      refresh();
    },
    [api, refresh],
  );
  const reorder = useCallback(
    async (ids: number[]) => {
      try {
        await api.reorderQueue(ids);
      } finally {
        refreshQueue();
      }
    },
    [api, refreshQueue],
  );

  return (
    <main className="dashboard">
      <div className="col-field">
        <FieldPanel
          field={store.field}
          now={now}
          userRole={userRole}
          onConfirmGo={(run, generation) => api.confirmGoNoGo(run, generation)}
          onStopParticipant={(pid) => api.stopParticipant(pid)}
        />
      </div>
      <div className="col-left">
        <QueuePanel
          runs={queue.data}
          error={queue.error}
          onAction={act}
          onReorder={reorder}
          userRole={userRole}
        />
        <SchedulePanel
          scenarios={scenarios.data}
          selectedKey={selectedKey}
          onSelect={setSelectedKey}
          onSchedule={schedule}
          userRole={userRole}
        />
      </div>
      <section className="panel col-live" aria-label="Live run">
        <h2>
          Live {activeRunId !== null ? `— run #${activeRunId}` : "— no active run"}
          {mapKey ? <span className="muted"> ({mapKey})</span> : null}
        </h2>
        {step && (
          <p
            className={`next-step next-${step.tone}`}
            data-testid="next-step"
            data-tone={step.tone}
          >
            {step.text}
          </p>
        )}
        <LiveControls
          run={activeRun}
          field={field}
          userRole={userRole}
          onAction={act}
          onReset={() => api.resetField()}
          onConfirm={() => api.confirmGo()}
        />
        <PlannerReadout
          store={store}
          now={now}
          targetPetS={targetPetS}
          commandPetS={commandPetS}
          risk={shownScenario?.risk ?? null}
        />
        {mapError && <p className="error">Map not loaded: {mapError}</p>}
        <LiveMap store={store} map={map} colours={colours} probe={probe} />
        <div className="charts">
          <SpeedChart store={store} colours={colours} />
          <PetChart
            store={store}
            colours={colours}
            targetPetS={targetPetS}
            commandPetS={commandPetS}
            risk={shownScenario?.risk ?? null}
          />
        </div>
      </section>
      <div className="col-bottom">
        <RunsHistory runs={latestRuns} error={runs.error} title="Latest runs" />
      </div>
    </main>
  );
}
