import type { MapBounds } from "../api/types";

/** World (metres, x east, y north) → canvas pixels (y down): px = ox + x·scale, py = oy − y·scale. */
export interface MapView {
  /** Pixels per metre. */
  scale: number;
  ox: number;
  oy: number;
}

/**
 * What the map shows, independent of the canvas size: the world point at the canvas centre
 * and the half-width (m) of the square that fits the canvas's shorter side. Zoom and pan
 * change this; a resize keeps it, so the same part of the field stays in view.
 */
export interface MapFrame {
  cx: number;
  cy: number;
  halfM: number;
}

/** The intersection box, ±35 m around the conflict-area origin: the default framing. */
export const DEFAULT_FRAME: MapFrame = { cx: 0, cy: 0, halfM: 35 };

/** Zoom limits (half-width of the view, m): a vehicle's width to the whole test track. */
export const MIN_HALF_M = 3;
export const MAX_HALF_M = 400;

/** The frame that shows all of `bounds`. */
export function frameOfBounds(bounds: MapBounds): MapFrame {
  return {
    cx: (bounds.xmin + bounds.xmax) / 2,
    cy: (bounds.ymin + bounds.ymax) / 2,
    halfM: clampHalf(Math.max(bounds.xmax - bounds.xmin, bounds.ymax - bounds.ymin) / 2),
  };
}

/** The view that shows `frame` on a canvas of the given size. */
export function viewOf(frame: MapFrame, widthPx: number, heightPx: number): MapView {
  const scale = Math.max(Math.min(widthPx, heightPx), 1) / (2 * frame.halfM);
  return { scale, ox: widthPx / 2 - frame.cx * scale, oy: heightPx / 2 + frame.cy * scale };
}

export function toCanvas(view: MapView, x: number, y: number): [number, number] {
  return [view.ox + x * view.scale, view.oy - y * view.scale];
}

export function toWorld(view: MapView, px: number, py: number): [number, number] {
  return [(px - view.ox) / view.scale, (view.oy - py) / view.scale];
}

function clampHalf(halfM: number): number {
  return Math.min(MAX_HALF_M, Math.max(MIN_HALF_M, halfM));
}

/**
 * Zoom by `factor` (> 1 zooms in) keeping the world point under canvas pixel (px, py) where
 * it is, as map applications do under the mouse wheel.
 */
export function zoomAt(
  frame: MapFrame,
  widthPx: number,
  heightPx: number,
  px: number,
  py: number,
  factor: number,
): MapFrame {
  const view = viewOf(frame, widthPx, heightPx);
  const [wx, wy] = toWorld(view, px, py);
  const halfM = clampHalf(frame.halfM / factor);
  const scale = Math.max(Math.min(widthPx, heightPx), 1) / (2 * halfM);
  return { cx: wx - (px - widthPx / 2) / scale, cy: wy + (py - heightPx / 2) / scale, halfM };
}

/** Move the map with the pointer: a drag by (dx, dy) pixels. */
export function panBy(
  frame: MapFrame,
  widthPx: number,
  heightPx: number,
  dxPx: number,
  dyPx: number,
): MapFrame {
  const { scale } = viewOf(frame, widthPx, heightPx);
  return { ...frame, cx: frame.cx - dxPx / scale, cy: frame.cy + dyPx / scale };
}

/** Zoom factor for one wheel event: smooth for trackpads, one notch ≈ ×1.2 for a mouse. */
export function wheelFactor(deltaY: number, deltaMode: number): number {
  const px = deltaMode === 1 ? deltaY * 16 : deltaMode === 2 ? deltaY * 400 : deltaY;
  return Math.exp(-px * 0.0015);
}

/** How much wider than needed the map frames the participants when it has to move. */
export const REFRAME_SLACK = 1.25;

/** Room around each participant when the map frames them, m (a car length and then some). */
export const PARTICIPANT_MARGIN_M = 8;

function contains(frame: MapFrame, xmin: number, ymin: number, xmax: number, ymax: number) {
  return (
    xmin >= frame.cx - frame.halfM &&
    xmax <= frame.cx + frame.halfM &&
    ymin >= frame.cy - frame.halfM &&
    ymax <= frame.cy + frame.halfM
  );
}

/**
 * The default framing: every participant (with {@link PARTICIPANT_MARGIN_M} around it) and the
 * intersection box. `current` is kept while it still shows them all and is at most twice as
 * wide as they need, so that the view does not creep with every sample (each move redraws the
 * static layer) but follows a VUT that approaches from far away, and zooms in as it comes.
 */
export function frameAround(
  points: readonly (readonly [number, number])[],
  current: MapFrame | null,
  marginM = PARTICIPANT_MARGIN_M,
): MapFrame {
  let xmin = DEFAULT_FRAME.cx - DEFAULT_FRAME.halfM;
  let xmax = DEFAULT_FRAME.cx + DEFAULT_FRAME.halfM;
  let ymin = DEFAULT_FRAME.cy - DEFAULT_FRAME.halfM;
  let ymax = DEFAULT_FRAME.cy + DEFAULT_FRAME.halfM;
  for (const [x, y] of points) {
    if (!Number.isFinite(x) || !Number.isFinite(y)) continue;
    xmin = Math.min(xmin, x - marginM);
    xmax = Math.max(xmax, x + marginM);
    ymin = Math.min(ymin, y - marginM);
    ymax = Math.max(ymax, y + marginM);
  }
  const needHalf = Math.max(xmax - xmin, ymax - ymin) / 2;
  if (current && contains(current, xmin, ymin, xmax, ymax) && current.halfM <= 2 * needHalf) {
    return current;
  }
  // A quarter more than needed, so that the next seconds of movement fit without a move (each
  // move redraws the static layer: a slow frame).
  return {
    cx: (xmin + xmax) / 2,
    cy: (ymin + ymax) / 2,
    halfM: clampHalf(needHalf * REFRAME_SLACK),
  };
}
