import type uPlot from "uplot";
import type { Role } from "../api/types";
import { formatClock } from "../lib/format";
import type { ParticipantColours } from "../live/drawMap";

/** The narrowest a chart is drawn, px, however narrow its container. */
const MIN_WIDTH_PX = 200;

/** Tick labels of a time axis (unix s): "HH:MM:SS", local, 24 h. */
export function timeTicks(_u: uPlot, splits: number[]): string[] {
  return splits.map((s) => formatClock(s));
}

/** What the live and the replay charts share: size, no legend or cursor, the y axis label. */
export function baseOptions(
  wrap: HTMLElement,
  height: number,
  yLabel: string,
): Pick<uPlot.Options, "width" | "height" | "legend" | "cursor" | "axes"> {
  return {
    width: Math.max(MIN_WIDTH_PX, wrap.clientWidth),
    height,
    legend: { live: false },
    cursor: { show: false },
    // The time axis in the app's one time format (local, 24 h), not uPlot's 12 h default.
    axes: [
      { values: timeTicks, size: 40 },
      { label: yLabel, size: 50 },
    ],
  };
}

/** One participant's line, in its colour, broken where it has no data. */
export function lineSeries(
  id: string,
  role: Role | null,
  colours: ParticipantColours,
): uPlot.Series {
  return { label: id, stroke: colours.of(id, role), width: 1.5, spanGaps: false };
}

/** Keeps the chart as wide as `wrap`; returns the function that stops doing so. */
export function fitWidth(chart: uPlot, wrap: HTMLElement, height: number): () => void {
  const ro = new ResizeObserver(() =>
    chart.setSize({ width: Math.max(MIN_WIDTH_PX, wrap.clientWidth), height }),
  );
  ro.observe(wrap);
  return () => ro.disconnect();
}
