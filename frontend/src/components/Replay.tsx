import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Role, RunTelemetry, ScenarioMap, TimelineEvent } from "../api/types";
import { formatClock } from "../lib/format";
import { formatPsi, symmetricPetRange } from "../lib/psi";
import { coverage, plannerAt, poseToShow, REPLAY_MAX_GAP_S, replaySpan } from "../lib/replay";
import { type RiskShape, riskBand, SEVERE_FILL, SEVERE_RISK } from "../lib/risk";
import { VEHICLE_STALE_AFTER_S } from "../lib/staleness";
import { type ParticipantColours, shapeFor } from "../live/drawMap";
import { onDemandLoop } from "../live/redrawLoop";
import { baseOptions, fitWidth, lineSeries } from "./chartOptions";
import { MapCanvas, type MapScene } from "./MapCanvas";

interface Props {
  telemetry: RunTelemetry;
  map: ScenarioMap | null;
  colours: ParticipantColours;
  /** The run's timeline (GET /api/runs/{id}/events), drawn on the charts and the scrub bar. */
  events?: TimelineEvent[] | null;
  /** ψ* (s), drawn on the PET chart as live; null for the baseline. */
  targetPetS?: number | null;
  /** The ψ the game was told when calibration moved it off ψ* (s), drawn fainter. */
  commandPetS?: number | null;
  /** The scenario's m and n: the severe band on the PET chart; null until loaded. */
  risk?: RiskShape | null;
}

/** Each kind of event in its own colour, on the charts and on the scrub bar alike. */
export const EVENT_COLOURS: Record<TimelineEvent["kind"], string> = {
  scheduled: "#adb5bd",
  armed: "#868e96",
  start: "#2f9e44",
  strategy: "#1971c2",
  trigger: "#f08c00",
  rationality_check: "#9c36b5",
  estop: "#e03131",
  end: "#212529",
};

/** A horizontal band of the y axis behind the lines (the severe zone, the ψ* line). */
interface Band {
  from: number;
  to: number;
  fill: string;
}

/** Half the width of the ψ* line, s (as the live chart's). */
const PSI_LINE_HALF_S = 0.04;

const SPEEDS = [0.25, 0.5, 1, 2, 4] as const;
const petRange = (min: number | null, max: number | null) => symmetricPetRange([min, max]);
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
  events,
  bands = [],
  yRange,
}: {
  lines: ChartLine[];
  colours: ParticipantColours;
  t: number;
  span: [number, number];
  yLabel: string;
  testId: string;
  events: TimelineEvent[];
  bands?: Band[];
  yRange?: (min: number | null, max: number | null) => [number, number];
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
        scales: {
          x: { time: true, range: () => span },
          ...(yRange ? { y: { range: (_u, min, max) => yRange(min, max) } } : {}),
        },
        series: [{}, ...lines.map((l) => lineSeries(l.id, l.role, colours))],
        hooks: {
          drawAxes: [
            (u: uPlot) => {
              // Behind the lines: the bands, then a dashed line per event.
              const { left, top, width, height } = u.bbox;
              const ctx = u.ctx;
              const dpr = window.devicePixelRatio || 1;
              ctx.save();
              ctx.beginPath();
              ctx.rect(left, top, width, height);
              ctx.clip();
              for (const b of bands) {
                const y0 = u.valToPos(b.to, "y", true);
                const y1 = u.valToPos(b.from, "y", true);
                ctx.fillStyle = b.fill;
                ctx.fillRect(left, y0, width, y1 - y0);
              }
              ctx.setLineDash([4 * dpr, 3 * dpr]);
              ctx.lineWidth = dpr;
              ctx.font = `${10 * dpr}px sans-serif`;
              events.forEach((e, i) => {
                const x = u.valToPos(e.at, "x", true);
                ctx.strokeStyle = EVENT_COLOURS[e.kind];
                ctx.beginPath();
                ctx.moveTo(x, top);
                ctx.lineTo(x, top + height);
                ctx.stroke();
                ctx.fillStyle = EVENT_COLOURS[e.kind];
                // Staggered over three rows, and left of the line near the right edge, so
                // that events close together (e-stop, then the abort) stay readable.
                const w = ctx.measureText(e.label).width;
                const tx = x + w + 4 * dpr > left + width ? x - w - 2 * dpr : x + 2 * dpr;
                ctx.fillText(e.label, tx, top + (10 + 11 * (i % 3)) * dpr);
              });
              ctx.restore();
            },
          ],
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
  }, [lines, colours, span, yLabel, events, bands, yRange]);

  useEffect(() => {
    // Only the time line moved: redraw without rebuilding the paths.
    if (Number.isFinite(t)) chartRef.current?.redraw(false);
  }, [t]);

  return (
    <div
      className="live-chart"
      ref={wrapRef}
      data-testid={testId}
      // Pixels cannot tell a browser test which line is a marker; this says how many are drawn.
      data-markers={events.filter((e) => e.at >= span[0] && e.at <= span[1]).length}
    />
  );
}

/**
 * The run's events as ticks along the scrub bar, at their share of the run; a click jumps
 * there. Events outside the replayed span (scheduled, armed) are left out: they are in the
 * run's event list.
 */
function ScrubMarks({
  events,
  span,
  onJump,
}: {
  events: TimelineEvent[];
  span: [number, number];
  onJump: (t: number) => void;
}) {
  const duration = Math.max(span[1] - span[0], 1e-6);
  return (
    <div className="replay-marks" data-testid="replay-marks">
      {events.map((e) => (
        <button
          type="button"
          key={`${e.kind}-${e.at}-${e.label}`}
          className="replay-mark"
          data-testid={`replay-mark-${e.kind}`}
          style={{
            left: `${(100 * (e.at - span[0])) / duration}%`,
            background: EVENT_COLOURS[e.kind],
          }}
          title={`${formatClock(e.at)} (+${(e.at - span[0]).toFixed(2)} s) ${e.label}${
            e.detail ? `: ${e.detail}` : ""
          }`}
          aria-label={`${e.label} at +${(e.at - span[0]).toFixed(2)} s`}
          onClick={() => onJump(e.at)}
        />
      ))}
    </div>
  );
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
export function Replay({
  telemetry,
  map,
  colours,
  events = null,
  targetPetS = null,
  commandPetS = null,
  risk = null,
}: Props) {
  const span = useMemo(() => replaySpan(telemetry), [telemetry]);
  // Only what happened while the run was replayable: the scrub bar and the charts span that.
  const shownEvents = useMemo(
    () =>
      span && events ? events.filter((e) => e.at >= span[0] - 0.5 && e.at <= span[1] + 0.5) : [],
    [events, span],
  );
  const petBands = useMemo((): Band[] => {
    const out: Band[] = [];
    if (risk) {
      const [from, to] = riskBand(SEVERE_RISK, risk.m_s, risk.n_s);
      out.push({ from, to, fill: SEVERE_FILL });
    }
    const line = (psi: number, fill: string) =>
      out.push({ from: psi - PSI_LINE_HALF_S, to: psi + PSI_LINE_HALF_S, fill });
    if (commandPetS !== null) line(commandPetS, "rgba(25, 113, 194, 0.35)");
    if (targetPetS !== null) line(targetPetS, "rgba(25, 113, 194, 0.8)");
    return out;
  }, [risk, targetPetS, commandPetS]);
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
      const pose = poseToShow(series, tRef.current);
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
        <div className="replay-scrub">
          <ScrubMarks
            events={shownEvents}
            span={span}
            onJump={(at) => {
              setPlaying(false);
              setT(Math.min(span[1], Math.max(span[0], at)));
            }}
          />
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
        </div>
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
        events={shownEvents}
      />
      {petLines.length > 0 && (
        <ReplayChart
          lines={petLines}
          colours={colours}
          t={t}
          span={span}
          yLabel="predicted ψ (s)"
          testId="replay-pet-chart"
          events={shownEvents}
          bands={petBands}
          yRange={petRange}
        />
      )}
    </div>
  );
}
