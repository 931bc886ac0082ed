// @vitest-environment node
import { describe, expect, it } from "vitest";
import { drawSite, ParticipantColours, ROLE_COLOURS, shapeFor } from "./drawMap";

describe("shapes and colours", () => {
  it("falls back to a generic target for a participant no map names", () => {
    expect(shapeFor(null, "t7", null)).toMatchObject({ role: "target", length_m: 3.65 });
    expect(shapeFor(null, "vut", "vut").length_m).toBeCloseTo(4.76);
  });

  it("gives the VUT blue and each target its own shade, stable per id", () => {
    const c = new ParticipantColours();
    expect(c.of("vut", "vut")).toBe(ROLE_COLOURS.vut);
    const t1 = c.of("t1", "target");
    const t2 = c.of("t2", null);
    expect(t1).not.toBe(t2);
    expect(c.of("t1", "target")).toBe(t1);
  });
});

describe("the site", () => {
  /** Records the text a canvas draws and where its arrow's head points. */
  function recorder() {
    const calls: Array<[string, number[]]> = [];
    const texts: Array<[string, number, number]> = [];
    const ctx = new Proxy(
      {},
      {
        get(_target, name: string) {
          if (name === "fillText")
            return (text: string, x: number, y: number) => texts.push([text, x, y]);
          return (...args: number[]) => calls.push([name, args]);
        },
        set: () => true,
      },
    ) as unknown as CanvasRenderingContext2D;
    return { ctx, calls, texts };
  }

  const site = {
    name: "millbrook",
    lat_deg: 52,
    lon_deg: -0.5,
    alt_m: 130,
    x_axis_bearing_deg: 90,
    utm_epsg: 32630,
    north_yaw_rad: Math.PI / 2,
    drivable_area: null,
    participant_areas: {
      t1: [
        [0, 0],
        [10, 0],
        [10, 10],
      ] as [number, number][],
    },
  };
  const view = { scale: 4, cx: 0, cy: 0, widthPx: 400, heightPx: 300 };

  it("points the north arrow up when +x is east, and names the site", () => {
    const { ctx, calls, texts } = recorder();
    drawSite(ctx, view as never, site, 400, new ParticipantColours(), { vehicles: {} } as never);
    const north = texts.find(([t]) => t === "N");
    expect(north).toBeDefined();
    const [, x, y] = north as [string, number, number];
    expect(x).toBeCloseTo(400 - 28);
    expect(y).toBeLessThan(30); // above the arrow's centre: up on the screen
    expect(texts.some(([t]) => t.startsWith("millbrook · x 90.0° from N"))).toBe(true);
    expect(texts.some(([t]) => t === "origin 52.00000° N, 0.50000° W")).toBe(true);
    // t1's area is traced as a closed outline through its three corners: three more points
    // and one more closed path than the same site without it.
    const bare = recorder();
    const noAreas = { ...site, participant_areas: {} };
    drawSite(bare.ctx, view as never, noAreas, 400, new ParticipantColours(), {
      vehicles: {},
    } as never);
    const count = (log: Array<[string, number[]]>, ...names: string[]) =>
      log.filter(([name]) => names.includes(name)).length;
    expect(count(calls, "moveTo", "lineTo") - count(bare.calls, "moveTo", "lineTo")).toBe(3);
    expect(count(calls, "closePath") - count(bare.calls, "closePath")).toBe(1);
  });

  it("turns the arrow with the bearing: north to the right when +x points north", () => {
    const { ctx, texts } = recorder();
    const turned = { ...site, x_axis_bearing_deg: 0, north_yaw_rad: 0 };
    drawSite(ctx, view as never, turned, 400, new ParticipantColours(), { vehicles: {} } as never);
    const [, x, y] = texts.find(([t]) => t === "N") as [string, number, number];
    expect(x).toBeGreaterThan(400 - 28); // +x is north: right on the screen
    expect(y).toBeCloseTo(30);
  });
});
