import { useCallback } from "react";
import type { ParticipantColours } from "../live/drawMap";
import { type LiveStore, SPEED_WINDOW_S } from "../live/store";
import { type ChartSeries, LiveChart } from "./LiveChart";

interface Props {
  store: LiveStore;
  colours: ParticipantColours;
}

const speedRange = (_min: number | null, max: number | null): [number, number] => [
  0,
  Math.max(5, Math.ceil((max ?? 0) + 0.5)),
];

/** Speed of every participant over the last {@link SPEED_WINDOW_S} seconds (backend time). */
export function SpeedChart({ store, colours }: Props) {
  const series = useCallback(
    (): ChartSeries[] =>
      [...store.vehicles.values()].map((t) => ({ id: t.id, role: t.role, data: t.speed })),
    [store],
  );
  return (
    <LiveChart
      store={store}
      colours={colours}
      series={series}
      windowS={SPEED_WINDOW_S}
      yLabel="speed (m/s)"
      yRange={speedRange}
      height={180}
      testId="speed-chart"
    />
  );
}
