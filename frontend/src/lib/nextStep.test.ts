// @vitest-environment node
import { describe, expect, it } from "vitest";
import type { FieldStatus } from "../api/types";
import { makeRun } from "../test/fixtures";
import { nextStep } from "./nextStep";

function field(over: Partial<FieldStatus> = {}): FieldStatus {
  return {
    state: "idle",
    estop_latched: false,
    hold_reason: null,
    active_run_id: null,
    ...over,
  } as FieldStatus;
}

describe("nextStep", () => {
  it("tells a newcomer on an empty field to schedule a run, or who may", () => {
    expect(nextStep(field(), null, [], "operator")?.text).toMatch(
      /^Nothing is scheduled\. Schedule a run/,
    );
    expect(nextStep(field(), null, [], "viewer")?.text).toContain(
      "An operator must schedule a run",
    );
  });

  it("says Start once the run is armed, and who presses it", () => {
    const armed = makeRun({ id: 7, state: "armed" });
    const f = field({ state: "armed", active_run_id: 7 });
    expect(nextStep(f, armed, [armed], "instructor")).toEqual({
      tone: "do",
      text: "Run #7 is armed. Press Start.",
    });
    expect(nextStep(f, armed, [armed], "operator")?.text).toBe(
      "Run #7 is armed. An instructor must press Start.",
    );
  });

  it("waits while a queued run is being armed, and while one runs", () => {
    const queued = makeRun({ id: 8, state: "queued" });
    expect(nextStep(field({ state: "resetting" }), null, [queued], "admin")?.tone).toBe("wait");
    const running = makeRun({ id: 8, state: "running" });
    expect(nextStep(field({ state: "running" }), running, [running], "admin")?.text).toMatch(
      /^Run #8 is running/,
    );
  });

  it("puts a latched e-stop and a hold first", () => {
    const armed = makeRun({ id: 7, state: "armed" });
    expect(nextStep(field({ estop_latched: true }), armed, [], "admin")?.text).toMatch(
      /^Emergency stop latched\. Press Reset e-stop/,
    );
    expect(nextStep(field({ hold_reason: "after a restart" }), null, [], "viewer")?.text).toContain(
      "An instructor must press Confirm re-arm",
    );
  });

  it("asks for the go/no-go a run waits for, and says why it cannot be given", () => {
    const queued = makeRun({ id: 9, state: "queued" });
    const gonogo = {
      run_id: 9,
      generation: 4,
      go: true,
      reason: null,
      required: true,
      confirmed: false,
      confirmed_by: null,
      confirmed_at: null,
      participants: [],
    };
    expect(nextStep(field({ gonogo }), null, [queued], "instructor")).toEqual({
      tone: "do",
      text: "Run #9 waits for its go/no-go: check it and press Confirm go.",
    });
    expect(nextStep(field({ gonogo }), null, [queued], "operator")?.text).toContain(
      "an instructor must check it and confirm",
    );
    const red = { ...gonogo, go: false, reason: "t1: no RTK fix (float)" };
    expect(nextStep(field({ gonogo: red }), null, [queued], "instructor")).toEqual({
      tone: "wait",
      text: "Run #9: no-go (t1: no RTK fix (float)). It arms once every check is green and an instructor confirms.",
    });
    // Confirmed, or not required: the usual next step.
    const done = { ...gonogo, confirmed: true };
    expect(nextStep(field({ gonogo: done }), null, [queued], "instructor")?.text).toMatch(
      /^Run #9 is next/,
    );
  });
});
