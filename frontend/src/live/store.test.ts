// @vitest-environment node
import { describe, expect, it, vi } from "vitest";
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
