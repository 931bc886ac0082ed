// @vitest-environment node
import { describe, expect, it, vi } from "vitest";
import type { PlannerMessage } from "../api/types";
import { makeField, makeRun, makeState } from "../test/fixtures";
import { LiveStore } from "./store";

function storeAt(start = 1000) {
  let now = start;
  const store = new LiveStore(() => now);
  return {
    store,
    advance: (s: number) => {
      now += s;
    },
  };
}

describe("LiveStore", () => {
  it("keeps the newest state per participant and its speed history", () => {
    const { store, advance } = storeAt();
    store.ingest(makeState({ t: 10, speed_mps: 1, seq: 1 }));
    advance(0.05);
    store.ingest(makeState({ t: 10.05, speed_mps: 2, seq: 2 }));
    const track = store.vehicles.get("t1");
    expect(track?.latest.seq).toBe(2);
    expect(track?.speed.toArrays()).toEqual([
      [10, 10.05],
      [1, 2],
    ]);
  });

  it("ignores out-of-order states", () => {
    const { store } = storeAt();
    store.ingest(makeState({ t: 10, seq: 2, x: 5 }));
    store.ingest(makeState({ t: 9.95, seq: 1, x: 4 }));
    expect(store.vehicles.get("t1")?.latest.x).toBe(5);
    expect(store.vehicles.get("t1")?.speed.length).toBe(1);
  });

  it("marks a hole in the stream as a gap in the speed line", () => {
    const { store } = storeAt();
    store.ingest(makeState({ t: 10, speed_mps: 3 }));
    store.ingest(makeState({ t: 12, speed_mps: 3 }));
    const [, v] = store.vehicles.get("t1")?.speed.toArrays() ?? [[], []];
    expect(v).toEqual([3, null, 3]);
  });

  it("estimates the backend clock from state times", () => {
    const { store } = storeAt(1000);
    store.ingest(makeState({ t: 1005 }));
    expect(store.serverNow()).toBeCloseTo(1005);
  });

  it("records field status from the stream without the type tag", () => {
    const { store } = storeAt(1000);
    store.ingest({ type: "field", ...makeField({ state: "armed" }) });
    expect(store.field?.value).toEqual(makeField({ state: "armed" }));
    expect(store.field?.receivedAt).toBe(1000);
  });

  it("notifies run listeners until unsubscribed", () => {
    const { store } = storeAt();
    const listener = vi.fn();
    const off = store.onRun(listener);
    store.ingest({ type: "run", run: makeRun({ id: 4 }) });
    off();
    store.ingest({ type: "run", run: makeRun({ id: 5 }) });
    expect(listener).toHaveBeenCalledTimes(1);
    expect(listener.mock.calls[0]?.[0].id).toBe(4);
  });

  it("goes from live to stale to reconnecting as the stream fails", () => {
    const { store, advance } = storeAt();
    store.setSocketState("connecting");
    expect(store.link()).toBe("reconnecting");
    store.setSocketState("open");
    advance(0.1);
    store.ingest({ type: "field", ...makeField() });
    expect(store.link()).toBe("live");
    advance(2);
    expect(store.link()).toBe("stale");
    store.setSocketState("closed");
    expect(store.link()).toBe("reconnecting");
  });

  it("forgets everything on reset", () => {
    const { store } = storeAt();
    store.ingest(makeState());
    store.setField(makeField());
    store.reset();
    expect(store.vehicles.size).toBe(0);
    expect(store.field).toBeNull();
  });
});

describe("LiveStore planner output", () => {
  const frame = (over: Partial<PlannerMessage> = {}): PlannerMessage => ({
    type: "planner",
    run_id: 4,
    participant: "t1",
    t: 100,
    predicted_pet_s: 2.5,
    predicted_psi_s: 2.5,
    strategy: "rush",
    plan: [
      [0, 0],
      [1, 1],
    ],
    cycle_ms: 12,
    alarm: null,
    ...over,
  });

  it("keeps the signed predicted ψ and cycle time per target", () => {
    const store = new LiveStore(() => 1);
    store.ingest(frame());
    store.ingest(frame({ t: 100.1, predicted_psi_s: 2.2, cycle_ms: 15 }));
    store.ingest(frame({ participant: "t2", t: 100.1, predicted_psi_s: null }));
    expect(store.planners.get("t1")?.pet.toArrays()).toEqual([
      [100, 100.1],
      [2.5, 2.2],
    ]);
    expect(store.planners.get("t1")?.cycleMs.toArrays()[1]).toEqual([12, 15]);
    expect(store.planners.get("t2")?.pet.toArrays()[1]).toEqual([null]);
    expect(store.planner?.value.participant).toBe("t2");
  });

  it("starts afresh when a new run's planner speaks", () => {
    const store = new LiveStore(() => 1);
    store.ingest(frame());
    store.ingest(frame({ run_id: 5, t: 200 }));
    expect(store.plannerRunId).toBe(5);
    expect(store.planners.get("t1")?.pet.length).toBe(1);
  });

  it("files frames without a participant under one track", () => {
    const store = new LiveStore(() => 1);
    store.ingest(frame({ participant: undefined }));
    expect([...store.planners.keys()]).toEqual(["plan"]);
  });

  it("tells queue listeners about a reorder", () => {
    const store = new LiveStore(() => 1);
    const l = vi.fn();
    const off = store.onQueue(l);
    store.ingest({ type: "queue" });
    off();
    store.ingest({ type: "queue" });
    expect(l).toHaveBeenCalledTimes(1);
  });

  it("tells open listeners each time the socket opens, so they refetch what it missed", () => {
    const store = new LiveStore(() => 1);
    const l = vi.fn();
    const off = store.onOpen(l);
    store.setSocketState("connecting");
    store.setSocketState("open");
    store.setSocketState("open");
    store.setSocketState("closed");
    store.setSocketState("open");
    expect(l).toHaveBeenCalledTimes(2);
    off();
    store.setSocketState("closed");
    store.setSocketState("open");
    expect(l).toHaveBeenCalledTimes(2);
  });
});

describe("LiveStore, participants no scenario names", () => {
  it("keeps them with no role, to be drawn as generic targets", () => {
    const store = new LiveStore(() => 1);
    store.ingest(makeState({ participant: "t7", role: null }));
    expect(store.vehicles.get("t7")?.role).toBeNull();
  });
});
