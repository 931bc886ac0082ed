import { useCallback, useEffect, useMemo, useRef, useState } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Role, RunTelemetry, ScenarioMap } from "../api/types";
import { coverage, poseAt, REPLAY_MAX_GAP_S, replaySpan } from "../lib/replay";
import { type ParticipantColours, shapeFor } from "../live/drawMap";
import { onDemandLoop } from "../live/redrawLoop";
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

/** Speed of every participant over the whole run, with a line at the scrubbed time. */
function ReplaySpeedChart({
  telemetry,
  map,
  colours,
  t,
  span,
}: Props & { t: number; span: [number, number] }) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const chartRef = useRef<uPlot | null>(null);
  const tRef = useRef(t);
  tRef.current = t;

  useEffect(() => {
    const wrap = wrapRef.current;
    if (!wrap) return;
    const ids = Object.keys(telemetry.participants);
    const tables: uPlot.AlignedData[] = ids.map((id) => {
      const s = telemetry.participants[id];
      return s ? [s.t, s.speed_mps] : [[], []];
    });
    const data = tables.length > 0 ? uPlot.join(tables) : ([[]] as uPlot.AlignedData);
    const chart = new uPlot(
      {
        width: Math.max(200, wrap.clientWidth),
        height: CHART_HEIGHT_PX,
        legend: { live: false },
        cursor: { show: false },
        scales: { x: { time: true, range: () => span } },
        axes: [{}, { label: "speed (m/s)", size: 50 }],
        series: [
          {},
          ...ids.map((id) => ({
            label: id,
            stroke: colours.of(id, roleOf(map, id)),
            width: 1.5,
            spanGaps: false,
          })),
        ],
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
    const ro = new ResizeObserver(() =>
      chart.setSize({ width: Math.max(200, wrap.clientWidth), height: CHART_HEIGHT_PX }),
    );
    ro.observe(wrap);
    return () => {
      ro.disconnect();
      chart.destroy();
      chartRef.current = null;
    };
  }, [telemetry, map, colours, span]);

  useEffect(() => {
    // Only the time line moved: redraw without rebuilding the paths.
    if (Number.isFinite(t)) chartRef.current?.redraw(false);
  }, [t]);

  return <div className="live-chart" ref={wrapRef} data-testid="replay-speed-chart" />;
}

/**
 * The run again, from its persisted telemetry: scrub (or play) a timeline and the map and the
 * speed chart show that moment. Interpolated between samples; across a hole in the record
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
    return { vehicles, plans: [], banner: null };
  }, [telemetry, map, colours]);
  const version = useMemo(() => Math.round(t * 1000), [t]);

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
      <ReplaySpeedChart telemetry={telemetry} map={map} colours={colours} t={t} span={span} />
    </div>
  );
}
