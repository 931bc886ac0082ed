import { useCallback, useEffect, useMemo, useState } from "react";
import { type ApiClient, errorText } from "../api/client";
import type { LinkSummary, RunTelemetry, TimelineEvent } from "../api/types";
import { Downloads } from "../components/Downloads";
import { LinkStatsTable } from "../components/LinkStatsTable";
import { Replay } from "../components/Replay";
import { RunDetailPanel } from "../components/RunDetailPanel";
import { RunVerdict } from "../components/RunVerdict";
import { usePolling } from "../lib/hooks";
import { commandedPet, requestedPet } from "../lib/psi";
import { useScenarios } from "../lib/scenarios";
import { useScenarioMap } from "../lib/useScenarioMap";
import { ParticipantColours } from "../live/drawMap";

interface Props {
  api: ApiClient;
  runId: number;
}

/** A run that is not over yet is re-read this often, so its page follows it to the end. */
const ACTIVE_POLL_MS = 2000;
const ENDED = new Set(["completed", "aborted", "cancelled"]);

/** One run: its detail, its files, and its replay over the persisted telemetry. */
export function RunView({ api, runId }: Props) {
  const detail = usePolling(
    useCallback(() => api.run(runId), [api, runId]),
    ACTIVE_POLL_MS,
  );
  const run = detail.data?.id === runId ? detail.data : null;
  const ended = run ? ENDED.has(run.state) : false;
  const started = run?.started_at !== null && run?.started_at !== undefined;

  const [telemetry, setTelemetry] = useState<RunTelemetry | null>(null);
  const [telemetryError, setTelemetryError] = useState<string | null>(null);
  // Loaded once the run has ended (the record is complete), or as it stands for a running run.
  const telemetryKey = run && started ? `${runId}-${ended ? "ended" : "partial"}` : null;
  useEffect(() => {
    if (telemetryKey === null) return;
    let alive = true;
    setTelemetryError(null);
    api.telemetry(runId).then(
      (t) => alive && setTelemetry(t),
      (e) => alive && setTelemetryError(errorText(e)),
    );
    return () => {
      alive = false;
    };
  }, [api, runId, telemetryKey]);

  const [links, setLinks] = useState<LinkSummary[] | null>(null);
  useEffect(() => {
    if (telemetryKey === null) return;
    let alive = true;
    api.links(runId).then(
      (l) => alive && setLinks(l),
      () => alive && setLinks([]), // the table says there is nothing; the run page stays usable
    );
    return () => {
      alive = false;
    };
  }, [api, runId, telemetryKey]);

  // The replay's markers: fetched with the telemetry (and again when the run ends); a replay
  // without them is still a replay, so a failure only leaves them out.
  const [timeline, setTimeline] = useState<TimelineEvent[] | null>(null);
  useEffect(() => {
    if (telemetryKey === null) return;
    let alive = true;
    api.timeline(runId).then(
      (t) => alive && setTimeline(t.events),
      () => alive && setTimeline(null),
    );
    return () => {
      alive = false;
    };
  }, [api, runId, telemetryKey]);
  const scenarios = useScenarios(api);
  const scenario = scenarios.data?.find((s) => s.key === run?.scenario_key) ?? null;
  const targetPetS = requestedPet(run, scenario);

  const { map } = useScenarioMap(api, run?.scenario_key ?? null);
  const colours = useMemo(() => new ParticipantColours(), []);

  return (
    <main className="page run-page" data-testid={`run-page-${runId}`}>
      <p>
        <a href="#/history">← history</a>
      </p>
      {detail.error && (
        <p className="error">
          Run #{runId}: {detail.error}
        </p>
      )}
      {!run ? (
        <p className="muted">Loading run #{runId}…</p>
      ) : (
        <div className="run-grid">
          <div className="run-col">
            <RunDetailPanel run={run} />
            <RunVerdict api={api} run={run} />
            <Downloads api={api} runId={runId} started={started} />
            {started && <LinkStatsTable links={links} />}
          </div>
          <section className="panel run-replay" aria-label="Replay">
            <h2>Replay</h2>
            {!started ? (
              <p className="muted">The run has not started: nothing to replay.</p>
            ) : telemetryError ? (
              <p className="error">Telemetry not loaded: {telemetryError}</p>
            ) : !telemetry || telemetry.run_id !== runId ? (
              <p className="muted">Loading telemetry…</p>
            ) : (
              <>
                {!ended && (
                  <p className="late">
                    The run is still going: this is the record so far; it reloads when the run ends.
                  </p>
                )}
                <Replay
                  telemetry={telemetry}
                  map={map}
                  colours={colours}
                  events={timeline}
                  targetPetS={targetPetS}
                  commandPetS={commandedPet(run, targetPetS)}
                  risk={scenario?.risk ?? null}
                />
              </>
            )}
          </section>
        </div>
      )}
    </main>
  );
}
