import type { PlannerMessage } from "../api/types";
import { formatSeconds } from "../lib/format";
import { VEHICLE_STALE_AFTER_S } from "../lib/staleness";
import type { Received } from "../live/store";

interface Props {
  planner: Received<PlannerMessage> | null;
  now: number;
}

/** Live predicted PET and strategy; marked stale once the planner goes quiet. */
export function PlannerReadout({ planner, now }: Props) {
  if (!planner) {
    return (
      <div className="planner muted" data-testid="planner">
        planner: no output
      </div>
    );
  }
  const age = now - planner.receivedAt;
  const stale = age > VEHICLE_STALE_AFTER_S;
  const p = planner.value;
  return (
    <div className={stale ? "planner stale" : "planner"} data-testid="planner">
      <span>run #{p.run_id}</span>
      <span>
        predicted PET{" "}
        <strong data-testid="predicted-pet">{formatSeconds(p.predicted_pet_s)}</strong>
      </span>
      <span>
        strategy <strong data-testid="strategy">{p.strategy ?? "—"}</strong>
      </span>
      {stale && <span className="error">stale {age.toFixed(1)} s</span>}
    </div>
  );
}
