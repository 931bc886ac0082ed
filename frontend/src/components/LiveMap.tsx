import { useEffect, useRef } from "react";
import type { ScenarioMap } from "../api/types";
import { fitView } from "../lib/mapView";
import { VEHICLE_STALE_AFTER_S } from "../lib/staleness";
import {
  drawBanner,
  drawPlan,
  drawStatic,
  drawVehicle,
  type ParticipantColours,
  shapeFor,
} from "../live/drawMap";
import { startRedrawLoop } from "../live/redrawLoop";
import type { LiveStore } from "../live/store";

interface Props {
  store: LiveStore;
  map: ScenarioMap | null;
  colours: ParticipantColours;
}

/**
 * Top-down map: the static layer is rendered once per map/size into an offscreen canvas;
 * each redraw (see startRedrawLoop) blits it and draws the vehicles on top.
 */
export function LiveMap({ store, map, colours }: Props) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const canvasRef = useRef<HTMLCanvasElement>(null);

  useEffect(() => {
    const wrap = wrapRef.current;
    const canvas = canvasRef.current;
    const ctx = canvas?.getContext("2d");
    if (!wrap || !canvas || !ctx) return;

    let cssW = 0;
    let cssH = 0;
    let dpr = 1;
    let staticLayer: HTMLCanvasElement | null = null;

    const resize = () => {
      const rect = wrap.getBoundingClientRect();
      cssW = Math.max(1, Math.floor(rect.width));
      cssH = Math.max(1, Math.floor(rect.height));
      dpr = window.devicePixelRatio || 1;
      canvas.width = Math.round(cssW * dpr);
      canvas.height = Math.round(cssH * dpr);
      staticLayer = null;
    };

    const draw = () => {
      const now = store.now();

      const view = map ? fitView(map.bounds, cssW, cssH, 10) : null;
      if (map && view && !staticLayer) {
        staticLayer = document.createElement("canvas");
        staticLayer.width = canvas.width;
        staticLayer.height = canvas.height;
        const sctx = staticLayer.getContext("2d");
        if (sctx) {
          sctx.setTransform(dpr, 0, 0, dpr, 0, 0);
          drawStatic(sctx, view, map, cssW, cssH, colours);
        }
      }
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.clearRect(0, 0, canvas.width, canvas.height);
      if (staticLayer) ctx.drawImage(staticLayer, 0, 0);
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      if (!view) {
        drawBanner(ctx, cssW, "no map loaded");
        return;
      }

      const planner = store.planner;
      if (planner?.value.plan && now - planner.receivedAt <= VEHICLE_STALE_AFTER_S) {
        drawPlan(ctx, view, planner.value.plan);
      }
      for (const track of store.vehicles.values()) {
        const age = now - track.receivedAt;
        drawVehicle(
          ctx,
          view,
          track.latest,
          shapeFor(map, track.id, track.role),
          colours.of(track.id, track.role),
          age > VEHICLE_STALE_AFTER_S ? age : null,
        );
      }
      const link = store.link();
      if (link !== "live") drawBanner(ctx, cssW, `link ${link}: positions are not live`);
    };

    resize();
    const loop = startRedrawLoop(store, draw);
    const ro = new ResizeObserver(() => {
      resize();
      loop.invalidate();
    });
    ro.observe(wrap);
    return () => {
      loop.stop();
      ro.disconnect();
    };
  }, [store, map, colours]);

  return (
    <div className="map-wrap" ref={wrapRef}>
      <canvas ref={canvasRef} data-testid="map" aria-label="Live map" />
    </div>
  );
}
