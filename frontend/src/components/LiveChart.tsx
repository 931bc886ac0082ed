import { useEffect, useRef } from "react";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import type { Role } from "../api/types";
import type { RingBuffer } from "../lib/ringBuffer";
import type { ParticipantColours } from "../live/drawMap";
import { startRedrawLoop } from "../live/redrawLoop";
import type { LiveStore } from "../live/store";
import { baseOptions, fitWidth, lineSeries } from "./chartOptions";

export interface ChartSeries {
  id: string;
  role: Role | null;
  data: RingBuffer;
}

/** A horizontal band of the y axis, shaded behind the lines (e.g. the severe-PET zone). */
export interface YBand {
  from: number;
  to: number;
  fill: string;
}

interface Props {
  store: LiveStore;
  colours: ParticipantColours;
  /** Read at every redraw: the series to plot now. */
  series: () => ChartSeries[];
  windowS: number;
  yLabel: string;
  yRange: (min: number | null, max: number | null) => [number, number];
  bands?: YBand[];
  height: number;
  testId: string;
}

/** Draws the bands in data coordinates, clipped to the plot area. */
function bandsPlugin(bands: YBand[]): uPlot.Plugin {
  return {
    hooks: {
      drawAxes: (u: uPlot) => {
        const { left, top, width, height } = u.bbox;
        const ctx = u.ctx;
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
        ctx.restore();
      },
    },
  };
}

/**
 * A scrolling chart of live series against backend time, the last `windowS` seconds. One uPlot
 * instance for the component's life: new series are added as they appear, data is replaced at
 * most at 20 Hz inside an animation frame. The right edge is "now", so a series that stops
 * visibly falls behind instead of looking current.
 */
export function LiveChart({
  store,
  colours,
  series,
  windowS,
  yLabel,
  yRange,
  bands,
  height,
  testId,
}: Props) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const seriesRef = useRef(series);
  seriesRef.current = series;
  const rangeRef = useRef(yRange);
  rangeRef.current = yRange;
  const bandsKey = JSON.stringify(bands ?? []);

  useEffect(() => {
    const wrap = wrapRef.current;
    if (!wrap) return;
    let xMax = store.serverNow();
    const ids: string[] = [];
    const opts: uPlot.Options = {
      ...baseOptions(wrap, height, yLabel),
      scales: {
        x: { time: true, range: () => [xMax - windowS, xMax] },
        y: { range: (_u, min, max) => rangeRef.current(min, max) },
      },
      series: [{}],
      plugins: [bandsPlugin(JSON.parse(bandsKey) as YBand[])],
    };
    const chart = new uPlot(opts, [[]], wrap);

    const draw = () => {
      const now = seriesRef.current();
      for (const s of now) {
        if (!ids.includes(s.id)) {
          ids.push(s.id);
          chart.addSeries(lineSeries(s.id, s.role, colours));
        }
      }
      xMax = store.serverNow();
      const tMin = xMax - windowS;
      const byId = new Map(now.map((s) => [s.id, s]));
      const tables: uPlot.AlignedData[] = ids.map((id) => {
        const s = byId.get(id);
        return s ? s.data.toArrays(tMin) : [[], []];
      });
      chart.setData(tables.length > 0 ? uPlot.join(tables) : [[]]);
    };
    const loop = startRedrawLoop(store, draw);

    const unfit = fitWidth(chart, wrap, height);
    return () => {
      loop.stop();
      unfit();
      chart.destroy();
    };
  }, [store, colours, windowS, yLabel, height, bandsKey]);

  return <div className="live-chart" ref={wrapRef} data-testid={testId} />;
}
