import { useCallback } from "react";
import { symmetricPetRange } from "../lib/psi";
import { type RiskShape, riskBand, SEVERE_FILL, SEVERE_RISK } from "../lib/risk";
import type { ParticipantColours } from "../live/drawMap";
import { type LiveStore, PLANNER_WINDOW_S } from "../live/store";
import { type ChartSeries, LiveChart } from "./LiveChart";

interface Props {
  store: LiveStore;
  colours: ParticipantColours;
  /** The ψ* the game is asked for (s), drawn as a line; null for the baseline. */
  targetPetS: number | null;
  /** The ψ the game was told, when calibration moved it off ψ* (s), drawn fainter. */
  commandPetS?: number | null;
  /** The scenario's m and n (from the API); null until it has loaded: no severe band yet. */
  risk: RiskShape | null;
}

/** Half the width of the ψ* line, s. */
const PSI_LINE_HALF_S = 0.04;

function severeBand(risk: RiskShape) {
  const [from, to] = riskBand(SEVERE_RISK, risk.m_s, risk.n_s);
  return { from, to, fill: SEVERE_FILL };
}
const petRange = (min: number | null, max: number | null) => symmetricPetRange([min, max]);

const line = (psi: number, fill: string) => ({
  from: psi - PSI_LINE_HALF_S,
  to: psi + PSI_LINE_HALF_S,
  fill,
});

/**
 * The planner's predicted signed PET ψ (> 0: the VUT first) per target over the last {@link PLANNER_WINDOW_S} seconds, with
 * the severe zone (r(ψ) > 0.85) shaded, the requested ψ* as a line and, fainter, the ψ the game
 * was told when a campaign's calibration moved it. Breaks where the planner had no prediction.
 */
export function PetChart({ store, colours, targetPetS, commandPetS = null, risk }: Props) {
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
      yLabel="predicted ψ (s)"
      yRange={petRange}
      bands={[
        ...(risk === null ? [] : [severeBand(risk)]),
        ...(commandPetS === null ? [] : [line(commandPetS, "rgba(25, 113, 194, 0.35)")]),
        ...(targetPetS === null ? [] : [line(targetPetS, "rgba(25, 113, 194, 0.8)")]),
      ]}
      height={180}
      testId="pet-chart"
    />
  );
}
