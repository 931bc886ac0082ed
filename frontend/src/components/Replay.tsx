import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Role, RunTelemetry, ScenarioMap } from "../api/types";
import { formatPsi } from "../lib/psi";
import { coverage, plannerAt, poseAt, REPLAY_MAX_GAP_S, replaySpan } from "../lib/replay";
import { VEHICLE_STALE_AFTER_S } from "../lib/staleness";
import { type ParticipantColours, shapeFor } from "../live/drawMap";
import { onDemandLoop } from "../live/redrawLoop";
import { baseOptions, fitWidth, lineSeries } from "./chartOptions";
import { MapCanvas, type MapScene } from "./MapCanvas";

interface Props {
  telemetry: RunTelemetry;
  map: ScenarioMap | null;
  colours: ParticipantColours;
}

const SPEEDS = [0.25, 0.5, 1, 2, 4] as const;
const STEP_S = 0.05;
const CHART_HEIGHT_PX = 200;

function roleOf(map: ScenarioMap | null, pid: string): Role {
  return map?.vehicles[pid]?.role ?? (pid === "vut" ? "vut" : "target");
}

interface ChartLine {
  id: string;
  role: Role;
  t: number[];
  y: (number | null)[];
}

/** Lines over the whole run, with a vertical line at the scrubbed time. */
function ReplayChart({
  lines,
  colours,
  t,
  span,
  yLabel,
  testId,
}: {
  lines: ChartLine[];
  colours: ParticipantColours;
  t: number;
  span: [number, number];
  yLabel: string;
  testId: string;
}) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const chartRef = useRef<uPlot | null>(null);
  const tRef = useRef(t);
  tRef.current = t;

  useEffect(() => {
    const wrap = wrapRef.current;
    if (!wrap) return;
    const tables: uPlot.AlignedData[] = lines.map((l) => [l.t, l.y]);
    const data = tables.length > 0 ? uPlot.join(tables) : ([[]] as uPlot.AlignedData);
    const chart = new uPlot(
      {
        ...baseOptions(wrap, CHART_HEIGHT_PX, yLabel),
        scales: { x: { time: true, range: () => span } },
        series: [{}, ...lines.map((l) => lineSeries(l.id, l.role, colours))],
        hooks: {
          draw: [
            (u: uPlot) => {
              const x = u.valToPos(tRef.current, "x", true);
              const { top, height } = u.bbox;
              u.ctx.save();
              u.ctx.strokeStyle = "#212529";
              u.ctx.lineWidth = 1.5 * (window.devicePixelRatio || 1);
              u.ctx.beginPath();
              u.ctx.moveTo(x, top);
              u.ctx.lineTo(x, top + height);
              u.ctx.stroke();
              u.ctx.restore();
            },
          ],
        },
      },
      data,
      wrap,
    );
    chartRef.current = chart;
    const unfit = fitWidth(chart, wrap, CHART_HEIGHT_PX);
    return () => {
      unfit();
      chart.destroy();
      chartRef.current = null;
    };
  }, [lines, colours, span, yLabel]);

  useEffect(() => {
    // Only the time line moved: redraw without rebuilding the paths.
    if (Number.isFinite(t)) chartRef.current?.redraw(false);
  }, [t]);

  return <div className="live-chart" ref={wrapRef} data-testid={testId} />;
}

/** The planner at the scrubbed time, per target: its predicted PET and strategy. */
function PlannerAt({ telemetry, t }: { telemetry: RunTelemetry; t: number }) {
  const targets = Object.entries(telemetry.planner ?? {});
  if (targets.length === 0) {
    return (
      <p className="muted" data-testid="replay-planner">
        No planner output recorded for this run.
      </p>
    );
  }
  return (
    <p className="replay-planner" data-testid="replay-planner">
      {targets.map(([pid, series]) => {
        const frame = plannerAt(series, t, VEHICLE_STALE_AFTER_S);
        return (
          <span key={pid}>
            {pid}:{" "}
            {frame
              ? `predicted ψ ${formatPsi(frame.predicted_psi_s)}, ${frame.strategy ?? "no strategy"}`
              : "no plan at this time"}{" "}
          </span>
        );
      })}
    </p>
  );
}

/**
 * The run again, from its persisted telemetry and planner output: scrub (or play) a timeline
 * and the map (with each target's plan and strategy), the planner readout and the charts show
 * that moment. Interpolated between samples; across a hole in the record
 * a vehicle stays where it was last recorded, hatched with its age, as it would be live.
 */
export function Replay({ telemetry, map, colours }: Props) {
  const span = useMemo(() => replaySpan(telemetry), [telemetry]);
  const cover = useMemo(() => coverage(telemetry), [telemetry]);
  const [t, setT] = useState<number>(() => span?.[0] ?? 0);
  const [playing, setPlaying] = useState(false);
  const [speed, setSpeed] = useState<number>(1);

  useEffect(() => {
    if (span && (t < span[0] || t > span[1])) setT(span[0]);
  }, [span, t]);

  const tRef = useRef(t);
  tRef.current = t;

  useEffect(() => {
    if (!playing || !span) return;
    let frame = 0;
    let last = performance.now();
    const tick = (now: number) => {
      const next = Math.min(span[1], tRef.current + ((now - last) / 1000) * speed);
      last = now;
      tRef.current = next;
      setT(next);
      if (next >= span[1]) setPlaying(false);
      else frame = requestAnimationFrame(tick);
    };
    frame = requestAnimationFrame(tick);
    return () => cancelAnimationFrame(frame);
  }, [playing, speed, span]);

  const scene = useCallback((): MapScene => {
    const vehicles: MapScene["vehicles"] = [];
    for (const [pid, series] of Object.entries(telemetry.participants)) {
      const pose = poseAt(series, tRef.current);
      if (!pose) continue;
      const role = roleOf(map, pid);
      vehicles.push({
        pose: { participant: pid, ...pose },
        shape: shapeFor(map, pid, role),
        colour: colours.of(pid, role),
        staleForS: pose.age_s > REPLAY_MAX_GAP_S ? pose.age_s : null,
        note: null,
      });
    }
    const plans: MapScene["plans"] = [];
    for (const [pid, series] of Object.entries(telemetry.planner ?? {})) {
      // As live: a plan older than a vehicle's staleness is not what the target was doing.
      const frame = plannerAt(series, tRef.current, VEHICLE_STALE_AFTER_S);
      if (!frame) continue;
      plans.push({ points: frame.plan, colour: colours.of(pid, roleOf(map, pid)) });
      const v = vehicles.find((x) => x.pose.participant === pid);
      if (v && frame.strategy) v.note = frame.strategy;
    }
    return { vehicles, plans, banner: null };
  }, [telemetry, map, colours]);
  const speedLines = useMemo(
    (): ChartLine[] =>
      Object.entries(telemetry.participants).map(([id, s]) => ({
        id,
        role: roleOf(map, id),
        t: s.t,
        y: s.speed_mps,
      })),
    [telemetry, map],
  );
  const petLines = useMemo(
    (): ChartLine[] =>
      Object.entries(telemetry.planner ?? {}).map(([id, s]) => ({
        id,
        role: roleOf(map, id),
        t: s.t,
        y: s.predicted_psi_s ?? [],
      })),
    [telemetry, map],
  );
  const version = Math.round(t * 1000);

  if (!span) {
    return (
      <p className="muted" data-testid="replay-empty">
        No telemetry recorded for this run.
      </p>
    );
  }
  const duration = span[1] - span[0];
  const holes = Object.entries(cover).filter(([, c]) => c.maxGapS > REPLAY_MAX_GAP_S);

  return (
    <div className="replay" data-testid="replay">
      <div className="replay-controls">
        <button
          type="button"
          data-testid="replay-play"
          onClick={() => {
            if (!playing && t >= span[1]) setT(span[0]);
            setPlaying(!playing);
          }}
        >
          {playing ? "Pause" : "Play"}
        </button>
        <select
          aria-label="Replay speed"
          value={speed}
          onChange={(e) => setSpeed(Number(e.target.value))}
        >
          {SPEEDS.map((s) => (
            <option key={s} value={s}>
              {s}×
            </option>
          ))}
        </select>
        <input
          type="range"
          className="replay-slider"
          data-testid="replay-slider"
          aria-label="Replay time"
          min={0}
          max={duration}
          step={STEP_S}
          value={Math.min(duration, Math.max(0, t - span[0]))}
          onChange={(e) => {
            setPlaying(false);
            setT(span[0] + Number(e.target.value));
          }}
        />
        <span className="replay-time" data-testid="replay-time">
          {(t - span[0]).toFixed(2)} s / {duration.toFixed(2)} s
        </span>
      </div>
      <p className="muted replay-coverage" data-testid="replay-coverage">
        {Object.entries(cover)
          .map(([pid, c]) => `${pid}: ${c.samples} samples`)
          .join(", ")}
        {holes.length > 0
          ? ` — holes in the record: ${holes
              .map(([pid, c]) => `${pid} up to ${c.maxGapS.toFixed(1)} s`)
              .join(", ")}`
          : ""}
      </p>
      <MapCanvas
        map={map}
        colours={colours}
        scene={scene}
        startLoop={onDemandLoop}
        version={version}
        testId="replay-map"
        label="Replay map"
      />
      <PlannerAt telemetry={telemetry} t={t} />
      <ReplayChart
        lines={speedLines}
        colours={colours}
        t={t}
        span={span}
        yLabel="speed (m/s)"
        testId="replay-speed-chart"
      />
      {petLines.length > 0 && (
        <ReplayChart
          lines={petLines}
          colours={colours}
          t={t}
          span={span}
          yLabel="predicted PET (s)"
          testId="replay-pet-chart"
        />
      )}
    </div>
  );
}
