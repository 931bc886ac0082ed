import { useCallback } from "react";
import { riskBand, SEVERE_RISK } from "../lib/risk";
import type { ParticipantColours } from "../live/drawMap";
import { type LiveStore, PLANNER_WINDOW_S } from "../live/store";
import { type ChartSeries, LiveChart } from "./LiveChart";

interface Props {
  store: LiveStore;
  colours: ParticipantColours;
}

const [SEVERE_LO, SEVERE_HI] = riskBand(SEVERE_RISK);
const BANDS = [{ from: SEVERE_LO, to: SEVERE_HI, fill: "rgba(224, 49, 49, 0.12)" }];

/** Symmetric around 0 so the sign (who passes first) reads at a glance; at least ±6 s. */
const petRange = (min: number | null, max: number | null): [number, number] => {
  const m = Math.max(6, Math.ceil(Math.max(Math.abs(min ?? 0), Math.abs(max ?? 0)) + 0.5));
  return [-m, m];
};

/**
 * The planner's predicted PET per target over the last {@link PLANNER_WINDOW_S} seconds, with
 * the severe zone (r(ψ) > 0.85) shaded. Breaks where the planner had no prediction.
 */
export function PetChart({ store, colours }: Props) {
  const series = useCallback(
    (): ChartSeries[] =>
      [...store.planners.values()].map((p) => ({
        id: p.id,
        role: store.vehicles.get(p.id)?.role ?? "target",
        data: p.pet,
      })),
    [store],
  );
  return (
    <LiveChart
      store={store}
      colours={colours}
      series={series}
      windowS={PLANNER_WINDOW_S}
      yLabel="predicted PET (s)"
      yRange={petRange}
      bands={BANDS}
      height={180}
      testId="pet-chart"
    />
  );
}
