/**
 * Canvas drawing of the top-down map. All functions draw in CSS pixels through a
 * {@link MapView}; the caller owns the context's device-pixel transform.
 */
import type { Point, Role, ScenarioMap, VehicleShape } from "../api/types";
import { type MapView, toCanvas } from "../lib/mapView";

export const ROLE_COLOURS: Record<Role, string> = {
  vut: "#1864ab",
  target: "#d9480f",
};
/** Warm and distinct from the VUT's blue first; enough for ten participants before repeating. */
const TARGET_SHADES = [
  "#d9480f",
  "#a61e4d",
  "#862e9c",
  "#5c940d",
  "#0b7285",
  "#e67700",
  "#5f3dc4",
  "#c2255c",
  "#364fc7",
];
const STALE_COLOUR = "#868e96";

/**
 * Hands out one colour per participant, the same on the map and on the chart: the VUT
 * blue, each target the next warm shade in order of first appearance.
 */
export class ParticipantColours {
  private readonly assigned = new Map<string, string>();
  private targets = 0;

  of(id: string, role: Role | null): string {
    let c = this.assigned.get(id);
    if (c === undefined) {
      c =
        role === "vut"
          ? ROLE_COLOURS.vut
          : (TARGET_SHADES[this.targets++ % TARGET_SHADES.length] ?? ROLE_COLOURS.target);
      this.assigned.set(id, c);
    }
    return c;
  }
}

/** Used when the map does not list a participant that appears on the stream. */
const FALLBACK_SHAPES: Record<Role, VehicleShape> = {
  vut: { role: "vut", length_m: 4.76, width_m: 1.85 },
  target: { role: "target", length_m: 3.65, width_m: 1.55 },
};

export function shapeFor(map: ScenarioMap | null, id: string, role: Role | null): VehicleShape {
  return map?.vehicles[id] ?? FALLBACK_SHAPES[role ?? "target"];
}

function tracePath(ctx: CanvasRenderingContext2D, view: MapView, pts: Point[], close: boolean) {
  ctx.beginPath();
  pts.forEach(([x, y], i) => {
    const [px, py] = toCanvas(view, x, y);
    if (i === 0) ctx.moveTo(px, py);
    else ctx.lineTo(px, py);
  });
  if (close) ctx.closePath();
}

/** The parts that do not move: roads, markings, conflict area, routes. */
export function drawStatic(
  ctx: CanvasRenderingContext2D,
  view: MapView,
  map: ScenarioMap,
  widthPx: number,
  heightPx: number,
  colours: ParticipantColours,
): void {
  ctx.fillStyle = "#e9ecef";
  ctx.fillRect(0, 0, widthPx, heightPx);

  ctx.fillStyle = "#495057";
  for (const poly of map.road_polygons) {
    tracePath(ctx, view, poly, true);
    ctx.fill();
  }

  ctx.strokeStyle = "#f8f9fa";
  ctx.lineWidth = Math.max(1, 0.15 * view.scale);
  for (const m of map.lane_markings) {
    ctx.setLineDash(m.style === "dashed" ? [3 * view.scale, 3 * view.scale] : []);
    tracePath(ctx, view, m.points, false);
    ctx.stroke();
  }
  ctx.setLineDash([]);

  if (map.conflict_area.length > 2) {
    ctx.fillStyle = "rgba(224, 49, 49, 0.35)";
    ctx.strokeStyle = "rgba(224, 49, 49, 0.9)";
    ctx.lineWidth = 1;
    tracePath(ctx, view, map.conflict_area, true);
    ctx.fill();
    ctx.stroke();
  }
  const [cx, cy] = toCanvas(view, map.conflict_point[0], map.conflict_point[1]);
  ctx.strokeStyle = "#c92a2a";
  ctx.beginPath();
  ctx.moveTo(cx - 4, cy - 4);
  ctx.lineTo(cx + 4, cy + 4);
  ctx.moveTo(cx + 4, cy - 4);
  ctx.lineTo(cx - 4, cy + 4);
  ctx.stroke();

  ctx.lineWidth = 1.5;
  ctx.setLineDash([6, 4]);
  for (const [id, route] of Object.entries(map.routes)) {
    const role = map.vehicles[id]?.role ?? "target";
    ctx.strokeStyle = colours.of(id, role);
    tracePath(ctx, view, route, false);
    ctx.stroke();
  }
  ctx.setLineDash([]);
  if (map.site) drawSite(ctx, view, map.site, widthPx, colours, map);
}

/**
 * The site's geofences (the drivable area in grey, each participant's area in its colour, both
 * dotted) and a north arrow in the top-right corner: on a real track the map frame's x axis is
 * wherever the survey put it, so "up" is not north.
 */
export function drawSite(
  ctx: CanvasRenderingContext2D,
  view: MapView,
  site: NonNullable<ScenarioMap["site"]>,
  widthPx: number,
  colours: ParticipantColours,
  map: ScenarioMap,
): void {
  ctx.lineWidth = 2;
  ctx.setLineDash([2, 3]);
  if (site.drivable_area) {
    ctx.strokeStyle = "#868e96";
    tracePath(ctx, view, site.drivable_area, true);
    ctx.stroke();
  }
  for (const [id, area] of Object.entries(site.participant_areas)) {
    ctx.strokeStyle = colours.of(id, map.vehicles[id]?.role ?? "target");
    tracePath(ctx, view, area, true);
    ctx.stroke();
  }
  ctx.setLineDash([]);
  // The canvas y axis points down: a map yaw θ is the screen direction (cos θ, -sin θ).
  const cx = widthPx - 28;
  const cy = 30;
  const dx = Math.cos(site.north_yaw_rad);
  const dy = -Math.sin(site.north_yaw_rad);
  ctx.strokeStyle = "#212529";
  ctx.fillStyle = "#212529";
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(cx - 14 * dx, cy - 14 * dy);
  ctx.lineTo(cx + 14 * dx, cy + 14 * dy);
  ctx.stroke();
  ctx.beginPath();
  ctx.moveTo(cx + 18 * dx, cy + 18 * dy);
  ctx.lineTo(cx + 8 * dx - 5 * dy, cy + 8 * dy + 5 * dx);
  ctx.lineTo(cx + 8 * dx + 5 * dy, cy + 8 * dy - 5 * dx);
  ctx.closePath();
  ctx.fill();
  ctx.font = "bold 12px sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.fillText("N", cx + 26 * dx, cy + 26 * dy);
  ctx.font = "11px sans-serif";
  ctx.textAlign = "right";
  ctx.fillText(`${site.name} · x ${site.x_axis_bearing_deg.toFixed(1)}° from N`, widthPx - 6, 62);
  const lat = `${Math.abs(site.lat_deg).toFixed(5)}° ${site.lat_deg >= 0 ? "N" : "S"}`;
  const lon = `${Math.abs(site.lon_deg).toFixed(5)}° ${site.lon_deg >= 0 ? "E" : "W"}`;
  ctx.fillText(`origin ${lat}, ${lon}`, widthPx - 6, 76);
}

let hatch: CanvasPattern | null = null;

function hatchPattern(ctx: CanvasRenderingContext2D): CanvasPattern | string {
  if (hatch) return hatch;
  const tile = document.createElement("canvas");
  tile.width = 6;
  tile.height = 6;
  const t = tile.getContext("2d");
  if (!t) return STALE_COLOUR;
  t.fillStyle = "#dee2e6";
  t.fillRect(0, 0, 6, 6);
  t.strokeStyle = STALE_COLOUR;
  t.lineWidth = 1.5;
  t.beginPath();
  t.moveTo(0, 6);
  t.lineTo(6, 0);
  t.stroke();
  hatch = ctx.createPattern(tile, "repeat");
  return hatch ?? STALE_COLOUR;
}

/** Where a vehicle is, in the map frame (a live state message or a replayed sample). */
export interface VehiclePose {
  participant: string;
  x: number;
  y: number;
  /** From east, counter-clockwise, rad. */
  yaw_rad: number;
  speed_mps: number;
}

/**
 * One vehicle as a rotated rectangle to scale, centred on (x, y), with a nose mark at the
 * front and its id. yaw is from east, counter-clockwise; the canvas y axis points down, so
 * the rotation is negated. A stale vehicle is drawn hatched grey with its age. `note` (e.g. the
 * game's strategy for this target) is appended to the label.
 */
export function drawVehicle(
  ctx: CanvasRenderingContext2D,
  view: MapView,
  state: VehiclePose,
  shape: VehicleShape,
  colour: string,
  staleForS: number | null,
  note: string | null = null,
): void {
  const [px, py] = toCanvas(view, state.x, state.y);
  const l = shape.length_m * view.scale;
  const w = shape.width_m * view.scale;
  const stale = staleForS !== null;
  ctx.save();
  ctx.translate(px, py);
  ctx.rotate(-state.yaw_rad);
  ctx.fillStyle = stale ? hatchPattern(ctx) : colour;
  ctx.strokeStyle = stale ? STALE_COLOUR : "#212529";
  ctx.lineWidth = 1;
  ctx.setLineDash(stale ? [3, 2] : []);
  ctx.fillRect(-l / 2, -w / 2, l, w);
  ctx.strokeRect(-l / 2, -w / 2, l, w);
  ctx.setLineDash([]);
  ctx.fillStyle = stale ? STALE_COLOUR : "#f8f9fa";
  ctx.beginPath();
  ctx.moveTo(l / 2, 0);
  ctx.lineTo(l / 2 - Math.min(l / 3, w), -w / 3);
  ctx.lineTo(l / 2 - Math.min(l / 3, w), w / 3);
  ctx.closePath();
  ctx.fill();
  ctx.restore();

  const base = stale
    ? `${state.participant} stale ${staleForS.toFixed(1)} s`
    : `${state.participant} ${state.speed_mps.toFixed(1)} m/s`;
  const label = note ? `${base} · ${note}` : base;
  ctx.font = "12px system-ui, sans-serif";
  ctx.textAlign = "left";
  ctx.textBaseline = "bottom";
  const lx = px + Math.max(l, w) / 2 + 3;
  const ly = py - 3;
  ctx.lineWidth = 3;
  ctx.strokeStyle = "rgba(255,255,255,0.85)";
  ctx.strokeText(label, lx, ly);
  ctx.fillStyle = stale ? "#495057" : colour;
  ctx.fillText(label, lx, ly);
}

/**
 * A target's planned trajectory as a dotted line in its colour, over a white casing so it
 * stands out from the route drawn beneath, with a dot at its end.
 */
export function drawPlan(
  ctx: CanvasRenderingContext2D,
  view: MapView,
  plan: Point[],
  colour: string,
): void {
  if (plan.length < 2) return;
  ctx.lineCap = "round";
  ctx.strokeStyle = "rgba(255,255,255,0.8)";
  ctx.lineWidth = 5;
  tracePath(ctx, view, plan, false);
  ctx.stroke();
  ctx.strokeStyle = colour;
  ctx.lineWidth = 2.5;
  ctx.setLineDash([1, 5]);
  tracePath(ctx, view, plan, false);
  ctx.stroke();
  ctx.setLineDash([]);
  ctx.lineCap = "butt";
  const last = plan[plan.length - 1] as Point;
  const [ex, ey] = toCanvas(view, last[0], last[1]);
  ctx.fillStyle = colour;
  ctx.beginPath();
  ctx.arc(ex, ey, 3.5, 0, 2 * Math.PI);
  ctx.fill();
}

/** A banner across the top of the map, e.g. when positions are not live. */
export function drawBanner(ctx: CanvasRenderingContext2D, widthPx: number, text: string): void {
  ctx.fillStyle = "rgba(255, 243, 191, 0.92)";
  ctx.fillRect(0, 0, widthPx, 22);
  ctx.fillStyle = "#5c3c00";
  ctx.font = "bold 12px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.fillText(text, widthPx / 2, 11);
}

/**
 * A vehicle outside the view: an arrow at the edge of the map pointing towards it, with its id
 * and how far beyond the edge it is, so zooming in never hides that someone is out there.
 */
export function drawOffscreen(
  ctx: CanvasRenderingContext2D,
  view: MapView,
  pose: VehiclePose,
  colour: string,
  widthPx: number,
  heightPx: number,
): void {
  const [px, py] = toCanvas(view, pose.x, pose.y);
  const inset = 14;
  const ex = Math.min(widthPx - inset, Math.max(inset, px));
  const ey = Math.min(heightPx - inset, Math.max(inset, py));
  const distM = Math.hypot(px - ex, py - ey) / view.scale;
  const angle = Math.atan2(py - ey, px - ex);
  ctx.save();
  ctx.translate(ex, ey);
  ctx.rotate(angle);
  ctx.fillStyle = colour;
  ctx.strokeStyle = "#fff";
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  ctx.moveTo(10, 0);
  ctx.lineTo(-6, -7);
  ctx.lineTo(-6, 7);
  ctx.closePath();
  ctx.fill();
  ctx.stroke();
  ctx.restore();
  const label = `${pose.participant} ${distM.toFixed(0)} m`;
  ctx.font = "bold 12px system-ui, sans-serif";
  ctx.textBaseline = "middle";
  ctx.textAlign = ex > widthPx / 2 ? "right" : "left";
  const lx = ex + (ex > widthPx / 2 ? -14 : 14);
  const ly = ey + (ey > heightPx / 2 ? -12 : 12);
  ctx.lineWidth = 3;
  ctx.strokeStyle = "rgba(255,255,255,0.9)";
  ctx.strokeText(label, lx, ly);
  ctx.fillStyle = colour;
  ctx.fillText(label, lx, ly);
}
