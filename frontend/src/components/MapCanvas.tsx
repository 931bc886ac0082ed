import { useEffect, useRef } from "react";
import type { Point, ScenarioMap, VehicleShape } from "../api/types";
import {
  DEFAULT_FRAME,
  frameAround,
  frameOfBounds,
  type MapFrame,
  panBy,
  toCanvas,
  viewOf,
  wheelFactor,
  zoomAt,
} from "../lib/mapView";
import {
  drawBanner,
  drawOffscreen,
  drawPlan,
  drawStatic,
  drawVehicle,
  type ParticipantColours,
  type VehiclePose,
} from "../live/drawMap";
import type { RedrawLoop } from "../live/redrawLoop";

export interface SceneVehicle {
  pose: VehiclePose;
  shape: VehicleShape;
  colour: string;
  /** Seconds without news, when that makes the position untrustworthy; else null. */
  staleForS: number | null;
  note: string | null;
}

/** What one frame of the map shows on top of the static layer. */
export interface MapScene {
  vehicles: SceneVehicle[];
  plans: Array<{ points: Point[]; colour: string }>;
  /** A warning across the top (e.g. "positions are not live"), or null. */
  banner: string | null;
}

interface Props {
  map: ScenarioMap | null;
  colours: ParticipantColours;
  /** Read at every frame: the picture to draw now. */
  scene: () => MapScene;
  /** Starts the loop that calls `draw` (the live stream's, or on demand for the replay). */
  startLoop: (draw: () => void) => RedrawLoop;
  /** Changing it asks for a redraw (the replay's scrubbed time). */
  version?: number;
  /** Called after each frame is drawn (the paint-lag probe). */
  onPainted?: () => void;
  testId: string;
  label: string;
}

const ZOOM_STEP = 1.5;

/**
 * Top-down map with zoom (wheel, buttons) and pan (drag). By default it frames every
 * participant and the intersection box, following them until the operator zooms or pans;
 * double-click (or "participants") returns to that. The static layer (roads, markings, conflict area, routes)
 * is rendered once per view and size into an offscreen canvas; each frame blits it and draws
 * the planned trajectories and the vehicles, to scale, on top.
 */
export function MapCanvas({
  map,
  colours,
  scene,
  startLoop,
  version,
  onPainted,
  testId,
  label,
}: Props) {
  const wrapRef = useRef<HTMLDivElement>(null);
  const canvasRef = useRef<HTMLCanvasElement>(null);
  const frameRef = useRef<MapFrame>(DEFAULT_FRAME);
  /** True while the view follows the participants (until a zoom or a pan). */
  const followRef = useRef(true);
  const sceneRef = useRef(scene);
  sceneRef.current = scene;
  const paintedRef = useRef(onPainted);
  paintedRef.current = onPainted;
  const loopRef = useRef<RedrawLoop | null>(null);
  /** Set by the drawing effect: moves the view and redraws. */
  const setFrameRef = useRef<(f: MapFrame | null) => void>(() => {});

  useEffect(() => {
    const wrap = wrapRef.current;
    const canvas = canvasRef.current;
    const ctx = canvas?.getContext("2d");
    if (!wrap || !canvas || !ctx) return;

    let cssW = 1;
    let cssH = 1;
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
      const s = sceneRef.current();
      if (followRef.current) {
        const framed = frameAround(
          s.vehicles.map((v) => [v.pose.x, v.pose.y] as const),
          frameRef.current,
        );
        if (framed !== frameRef.current) {
          frameRef.current = framed;
          staticLayer = null;
        }
      }
      const view = viewOf(frameRef.current, cssW, cssH);
      if (map && !staticLayer) {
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
      if (!map) {
        drawBanner(ctx, cssW, "no map loaded");
        paintedRef.current?.();
        return;
      }
      for (const plan of s.plans) drawPlan(ctx, view, plan.points, plan.colour);
      // Pixels cannot tell a browser test which line is a plan; this says how many are drawn.
      const drawn = String(s.plans.length);
      if (canvas.dataset.plans !== drawn) canvas.dataset.plans = drawn;
      const vehicles = String(s.vehicles.length);
      if (canvas.dataset.vehicles !== vehicles) canvas.dataset.vehicles = vehicles;
      for (const v of s.vehicles) {
        const [px, py] = toCanvas(view, v.pose.x, v.pose.y);
        if (px < 0 || py < 0 || px > cssW || py > cssH) {
          drawOffscreen(ctx, view, v.pose, v.staleForS === null ? v.colour : "#868e96", cssW, cssH);
        } else {
          drawVehicle(ctx, view, v.pose, v.shape, v.colour, v.staleForS, v.note);
        }
      }
      if (s.banner) drawBanner(ctx, cssW, s.banner);
      paintedRef.current?.();
    };

    resize();
    const loop = startLoop(draw);
    loopRef.current = loop;
    setFrameRef.current = (f: MapFrame | null) => {
      // null: follow the participants again.
      followRef.current = f === null;
      frameRef.current = f ?? frameRef.current;
      staticLayer = null;
      loop.invalidate();
    };

    const onWheel = (e: WheelEvent) => {
      e.preventDefault(); // the page must not scroll while zooming the map
      const rect = canvas.getBoundingClientRect();
      setFrameRef.current(
        zoomAt(
          frameRef.current,
          cssW,
          cssH,
          e.clientX - rect.left,
          e.clientY - rect.top,
          wheelFactor(e.deltaY, e.deltaMode),
        ),
      );
    };
    let drag: { id: number; x: number; y: number } | null = null;
    const onDown = (e: PointerEvent) => {
      if (e.button !== 0) return;
      drag = { id: e.pointerId, x: e.clientX, y: e.clientY };
      canvas.setPointerCapture?.(e.pointerId);
    };
    const onMove = (e: PointerEvent) => {
      if (!drag || drag.id !== e.pointerId) return;
      const dx = e.clientX - drag.x;
      const dy = e.clientY - drag.y;
      drag = { ...drag, x: e.clientX, y: e.clientY };
      setFrameRef.current(panBy(frameRef.current, cssW, cssH, dx, dy));
    };
    const onUp = (e: PointerEvent) => {
      if (drag?.id === e.pointerId) drag = null;
    };
    const onDouble = () => setFrameRef.current(null);
    canvas.addEventListener("wheel", onWheel, { passive: false });
    canvas.addEventListener("pointerdown", onDown);
    canvas.addEventListener("pointermove", onMove);
    canvas.addEventListener("pointerup", onUp);
    canvas.addEventListener("pointercancel", onUp);
    canvas.addEventListener("dblclick", onDouble);

    const ro = new ResizeObserver(() => {
      resize();
      loop.invalidate();
    });
    ro.observe(wrap);
    return () => {
      loop.stop();
      loopRef.current = null;
      ro.disconnect();
      canvas.removeEventListener("wheel", onWheel);
      canvas.removeEventListener("pointerdown", onDown);
      canvas.removeEventListener("pointermove", onMove);
      canvas.removeEventListener("pointerup", onUp);
      canvas.removeEventListener("pointercancel", onUp);
      canvas.removeEventListener("dblclick", onDouble);
    };
  }, [map, colours, startLoop]);

  useEffect(() => {
    if (version !== undefined) loopRef.current?.invalidate();
  }, [version]);

  const zoom = (factor: number) => {
    const c = canvasRef.current;
    const w = c?.clientWidth ?? 1;
    const h = c?.clientHeight ?? 1;
    setFrameRef.current(zoomAt(frameRef.current, w, h, w / 2, h / 2, factor));
  };

  return (
    <div className="map-wrap" ref={wrapRef}>
      <canvas ref={canvasRef} data-testid={testId} aria-label={label} />
      <div className="map-tools">
        <button type="button" title="Zoom in" onClick={() => zoom(ZOOM_STEP)}>
          +
        </button>
        <button type="button" title="Zoom out" onClick={() => zoom(1 / ZOOM_STEP)}>
          −
        </button>
        <button
          type="button"
          title="Every participant, followed as they move (double-click the map)"
          data-testid={`${testId}-fit`}
          onClick={() => setFrameRef.current(null)}
        >
          participants
        </button>
        <button
          type="button"
          title="The intersection, ±35 m"
          onClick={() => setFrameRef.current(DEFAULT_FRAME)}
        >
          intersection
        </button>
        <button
          type="button"
          title="The whole map"
          disabled={!map}
          onClick={() => map && setFrameRef.current(frameOfBounds(map.bounds))}
        >
          whole map
        </button>
      </div>
    </div>
  );
}
