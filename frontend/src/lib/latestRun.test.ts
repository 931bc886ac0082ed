// @vitest-environment node
import { describe, expect, it } from "vitest";
import { makeRun } from "../test/fixtures";
import { latestRun, withPushed } from "./latestRun";

describe("latestRun", () => {
  const running = makeRun({ id: 3, state: "running", started_at: 10, ended_at: null });
  const completed = makeRun({ id: 3, state: "completed", started_at: 10, ended_at: 30 });

  it("never shows an ended run running again, whichever copy is older", () => {
    expect(latestRun(running, completed).state).toBe("completed");
    expect(latestRun(completed, running).state).toBe("completed");
  });

  it("takes the pushed copy between equals, and the fetched one without a push", () => {
    const requeued = makeRun({ id: 4, state: "queued", armed_at: null });
    const armed = makeRun({ id: 4, state: "armed", armed_at: 5 });
    expect(latestRun(armed, requeued).state).toBe("queued");
    expect(latestRun(armed, undefined)).toBe(armed);
    expect(withPushed([running], new Map([[3, completed]]))?.[0]?.state).toBe("completed");
    expect(withPushed(null, new Map())).toBeNull();
  });
});
