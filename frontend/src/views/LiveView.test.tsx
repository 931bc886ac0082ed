import { render, screen, waitFor } from "@testing-library/react";
import { afterEach, describe, expect, it, vi } from "vitest";
import type { ApiClient } from "../api/client";
import { LiveStore } from "../live/store";
import { makeRun } from "../test/fixtures";
import { LiveView } from "./LiveView";

// The canvas and the charts need a real browser; what is tested here is how the queue and the
// latest runs are kept up to date.
vi.mock("../components/LiveMap", () => ({ LiveMap: () => null }));
vi.mock("../components/SpeedChart", () => ({ SpeedChart: () => null }));
vi.mock("../components/PetChart", () => ({ PetChart: () => null }));

function fakeApi() {
  const api = {
    scenarios: vi.fn().mockResolvedValue([]),
    queue: vi.fn().mockResolvedValue([makeRun({ id: 3 })]),
    runs: vi.fn().mockResolvedValue([makeRun({ id: 3 })]),
    scenarioMap: vi.fn().mockResolvedValue(null),
  };
  return api as unknown as ApiClient & typeof api;
}

afterEach(() => {
  vi.useRealTimers();
});

describe("LiveView", () => {
  it("fetches the queue and the latest runs on run and queue frames and on a reopened socket, never by the clock", async () => {
    vi.useFakeTimers({ shouldAdvanceTime: true });
    const api = fakeApi();
    const store = new LiveStore(() => 1);
    render(<LiveView api={api} store={store} userRole="operator" now={1} />);
    expect(await screen.findByTestId("queue-run-3")).toBeTruthy();
    expect(api.queue).toHaveBeenCalledTimes(1);
    expect(api.runs).toHaveBeenCalledTimes(1);

    await vi.advanceTimersByTimeAsync(10_000);
    expect(api.queue).toHaveBeenCalledTimes(1);
    expect(api.runs).toHaveBeenCalledTimes(1);

    store.ingest({ type: "run", run: makeRun({ id: 3, state: "armed" }) });
    await waitFor(() => expect(api.queue).toHaveBeenCalledTimes(2));
    expect(api.runs).toHaveBeenCalledTimes(2);

    store.ingest({ type: "queue" });
    await waitFor(() => expect(api.queue).toHaveBeenCalledTimes(3));
    expect(api.runs).toHaveBeenCalledTimes(2);

    store.setSocketState("closed");
    store.setSocketState("open");
    await waitFor(() => expect(api.queue).toHaveBeenCalledTimes(4));
    expect(api.runs).toHaveBeenCalledTimes(3);
  });
});
