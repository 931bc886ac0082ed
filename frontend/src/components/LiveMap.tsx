import { useCallback } from "react";
import type { ScenarioMap } from "../api/types";
import { VEHICLE_STALE_AFTER_S } from "../lib/staleness";
import { type ParticipantColours, shapeFor } from "../live/drawMap";
import type { PaintLagProbe } from "../live/paintLag";
import { startRedrawLoop } from "../live/redrawLoop";
import type { LiveStore } from "../live/store";
import { MapCanvas, type MapScene } from "./MapCanvas";

interface Props {
  store: LiveStore;
  map: ScenarioMap | null;
  colours: ParticipantColours;
  probe?: PaintLagProbe;
}

/**
 * The live map: every vehicle as last reported, each target's current plan from the
 * planner, and the game's strategy next to the target it is for. A vehicle silent for more
 * than a second is drawn hatched with its age; a plan older than that is not drawn at all
 * (an old plan is not what the target is doing); when the link is not live, a banner says so.
 */
export function LiveMap({ store, map, colours, probe }: Props) {
  const scene = useCallback((): MapScene => {
    const now = store.now();
    const plans: MapScene["plans"] = [];
    const notes = new Map<string, string>();
    for (const track of store.planners.values()) {
      if (now - track.latest.receivedAt > VEHICLE_STALE_AFTER_S) continue;
      const p = track.latest.value;
      const role = store.vehicles.get(track.id)?.role ?? "target";
      if (p.plan) plans.push({ points: p.plan, colour: colours.of(track.id, role) });
      if (p.strategy) notes.set(track.id, p.strategy);
    }
    const vehicles: MapScene["vehicles"] = [];
    for (const track of store.vehicles.values()) {
      const age = now - track.receivedAt;
      vehicles.push({
        pose: track.latest,
        shape: shapeFor(map, track.id, track.role),
        colour: colours.of(track.id, track.role),
        staleForS: age > VEHICLE_STALE_AFTER_S ? age : null,
        note: notes.get(track.id) ?? null,
      });
    }
    const link = store.link();
    return {
      plans,
      vehicles,
      banner: link === "live" ? null : `link ${link}: positions are not live`,
    };
  }, [store, map, colours]);

  const startLoop = useCallback((draw: () => void) => startRedrawLoop(store, draw), [store]);
  const onPainted = useCallback(() => probe?.painted(), [probe]);

  return (
    <MapCanvas
      map={map}
      colours={colours}
      scene={scene}
      startLoop={startLoop}
      onPainted={onPainted}
      testId="map"
      label="Live map"
    />
  );
}
