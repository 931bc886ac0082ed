import { describe, expect, it } from "vitest";
import { PaintLagProbe } from "./paintLag";

describe("PaintLagProbe", () => {
  it("records nothing until enabled", async () => {
    const probe = new PaintLagProbe();
    probe.arrived(Date.now() / 1000);
    probe.painted();
    await new Promise((r) => setTimeout(r, 10));
    expect(probe.drain()).toEqual({ samples: [], pending: 0, frames: 0 });
  });

  it("measures arrival to paint for every message the frame shows", async () => {
    const probe = new PaintLagProbe();
    probe.enable();
    const sent = Date.now() / 1000 - 0.05;
    probe.arrived(sent);
    probe.arrived(sent);
    await new Promise((r) => setTimeout(r, 20));
    probe.painted();
    probe.arrived(sent); // after the frame: waits for the next one
    await new Promise((r) => setTimeout(r, 10));
    const report = probe.drain();
    expect(report.frames).toBe(1);
    expect(report.pending).toBe(1);
    expect(report.samples).toHaveLength(2);
    const [, lagMs, sentToPaintMs, sentToArrivalMs, sentS] = report.samples[0] ?? [];
    expect(sentS).toBe(sent);
    expect(lagMs).toBeGreaterThanOrEqual(15);
    expect(sentToPaintMs).toBeGreaterThanOrEqual(60);
    expect(sentToArrivalMs).toBeGreaterThanOrEqual(40);
    expect(probe.drain().samples).toEqual([]);
  });
});
