import type { MapBounds } from "../api/types";

/** World (metres, x east, y north) → canvas pixels (y down): px = ox + x·scale, py = oy − y·scale. */
export interface MapView {
  /** Pixels per metre. */
  scale: number;
  ox: number;
  oy: number;
}

/** Largest uniform scale that fits `bounds` inside the canvas with `marginPx` on every side, centred. */
export function fitView(
  bounds: MapBounds,
  widthPx: number,
  heightPx: number,
  marginPx = 8,
): MapView {
  const w = Math.max(bounds.xmax - bounds.xmin, 1e-6);
  const h = Math.max(bounds.ymax - bounds.ymin, 1e-6);
  const availW = Math.max(widthPx - 2 * marginPx, 1);
  const availH = Math.max(heightPx - 2 * marginPx, 1);
  const scale = Math.min(availW / w, availH / h);
  const cx = (bounds.xmin + bounds.xmax) / 2;
  const cy = (bounds.ymin + bounds.ymax) / 2;
  return { scale, ox: widthPx / 2 - cx * scale, oy: heightPx / 2 + cy * scale };
}

export function toCanvas(view: MapView, x: number, y: number): [number, number] {
  return [view.ox + x * view.scale, view.oy - y * view.scale];
}
