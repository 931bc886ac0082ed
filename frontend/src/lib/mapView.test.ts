// @vitest-environment node
import { describe, expect, it } from "vitest";
import { fitView, toCanvas } from "./mapView";

describe("fitView", () => {
  const bounds = { xmin: -90, xmax: 90, ymin: -90, ymax: 90 };

  it("centres the map and points y up", () => {
    const v = fitView(bounds, 400, 400, 20);
    expect(v.scale).toBeCloseTo(2);
    expect(toCanvas(v, 0, 0)).toEqual([200, 200]);
    const [, yNorth] = toCanvas(v, 0, 90);
    const [, ySouth] = toCanvas(v, 0, -90);
    expect(yNorth).toBeCloseTo(20);
    expect(ySouth).toBeCloseTo(380);
    const [xEast] = toCanvas(v, 90, 0);
    expect(xEast).toBeCloseTo(380);
  });

  it("keeps the aspect ratio and fits the tighter dimension", () => {
    const v = fitView({ xmin: 0, xmax: 100, ymin: 0, ymax: 50 }, 300, 300, 0);
    expect(v.scale).toBeCloseTo(3);
    expect(toCanvas(v, 0, 0)[0]).toBeCloseTo(0);
    expect(toCanvas(v, 100, 50)[0]).toBeCloseTo(300);
    // Height 150 px centred in 300 px.
    expect(toCanvas(v, 0, 50)[1]).toBeCloseTo(75);
    expect(toCanvas(v, 0, 0)[1]).toBeCloseTo(225);
  });
});
