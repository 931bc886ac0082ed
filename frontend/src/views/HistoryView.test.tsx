import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import type { ApiClient } from "../api/client";
import type { Run, RunFilters } from "../api/types";
import { makeCampaignDetail, makeRun } from "../test/fixtures";
import { HistoryView } from "./HistoryView";

function fakeApi(runs: (f: RunFilters) => Run[]) {
  const api = {
    scenarios: vi.fn().mockResolvedValue([
      {
        key: "left-turn",
        name: "Unprotected left turn",
        description: "",
        methods: ["baseline", "troublemaker"],
        parameters: [],
        participants: [],
      },
    ]),
    runs: vi.fn(async (f: RunFilters) => runs(f)),
    campaigns: vi.fn().mockResolvedValue([makeCampaignDetail({ id: 3 })]),
  };
  return api as unknown as ApiClient & typeof api;
}

describe("HistoryView", () => {
  it("asks the backend for the filtered runs and starts again at the first page", async () => {
    const api = fakeApi(() => [makeRun({ id: 7, state: "completed" })]);
    render(<HistoryView api={api} />);
    expect(await screen.findByTestId("run-7")).toBeTruthy();
    expect(api.runs).toHaveBeenLastCalledWith({ limit: 50, offset: 0 });

    fireEvent.change(screen.getByTestId("filter-state"), { target: { value: "aborted" } });
    await waitFor(() =>
      expect(api.runs).toHaveBeenLastCalledWith({ limit: 50, offset: 0, state: "aborted" }),
    );
    await screen.findAllByRole("option", { name: "troublemaker" });
    fireEvent.change(screen.getByTestId("filter-method"), { target: { value: "troublemaker" } });
    fireEvent.change(screen.getByTestId("filter-scenario"), { target: { value: "left-turn" } });
    await waitFor(() =>
      expect(api.runs).toHaveBeenLastCalledWith({
        limit: 50,
        offset: 0,
        state: "aborted",
        method: "troublemaker",
        scenario_key: "left-turn",
      }),
    );
  });

  it("filters by campaign and shows each run's campaign and ψ*", async () => {
    const api = fakeApi(() => [makeRun({ id: 8, campaign_id: 3, psi_target_s: -1.25 })]);
    render(<HistoryView api={api} />);
    expect((await screen.findByTestId("run-campaign-8")).textContent).toBe("C3 ψ* -1.25 s");
    await screen.findByRole("option", { name: "#3 baseline proposal (2 runs)" });
    fireEvent.change(screen.getByTestId("filter-campaign"), { target: { value: "3" } });
    await waitFor(() =>
      expect(api.runs).toHaveBeenLastCalledWith({ limit: 50, offset: 0, campaign_id: 3 }),
    );
  });

  it("pages to older runs while a page is full", async () => {
    const api = fakeApi(({ offset = 0, limit = 50 }) =>
      Array.from({ length: offset === 0 ? limit : 3 }, (_, i) =>
        makeRun({ id: 1000 - offset - i }),
      ),
    );
    render(<HistoryView api={api} />);
    expect(await screen.findByTestId("run-1000")).toBeTruthy();
    expect(screen.getByTestId("history-range").textContent).toBe("runs 1–50");
    fireEvent.click(screen.getByTestId("history-older"));
    expect(await screen.findByTestId("run-950")).toBeTruthy();
    expect(screen.getByTestId("history-range").textContent).toBe("runs 51–53");
    expect((screen.getByTestId("history-older") as HTMLButtonElement).disabled).toBe(true);
  });
});
