// @vitest-environment node
import { describe, expect, it } from "vitest";
import { ParticipantColours, ROLE_COLOURS, shapeFor } from "./drawMap";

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
