import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { type ApiClient, ApiError } from "../api/client";
import type { CampaignDetail } from "../api/types";
import { makeCampaignDetail, makeCampaignRun, makeCampaignSummary } from "../test/fixtures";
import { CampaignView } from "./CampaignView";

function fakeApi(detail: CampaignDetail) {
  const api = {
    campaign: vi.fn().mockResolvedValue(detail),
    cancelCampaign: vi.fn().mockResolvedValue({
      campaign: detail,
      cancelled_run_ids: [11],
      still_running_run_ids: [10],
    }),
    campaignReport: vi.fn().mockResolvedValue({
      blob: new Blob(["<html></html>"], { type: "text/html" }),
      filename: "campaign-3.html",
    }),
    campaignOpenScenario: vi.fn().mockResolvedValue({
      blob: new Blob(["PK"], { type: "application/zip" }),
      filename: "campaign-3-openscenario.zip",
    }),
  };
  return api as unknown as ApiClient & typeof api;
}

const completed = makeCampaignDetail({
  spec: {
    ...makeCampaignDetail().spec,
    method: "troublemaker",
    calibrate: true,
    start_spread_m: 12.5,
  },
  status: "finished",
  progress: { total: 2, queued: 0, armed: 0, running: 0, completed: 2, aborted: 0, cancelled: 0 },
  runs: [
    makeCampaignRun({
      state: "completed",
      queue_position: null,
      psi_command_s: -1.05,
      start_offset_m: -8.66,
      signed_pet_s: -1.0,
      pet_error_s: 0.2,
      risk: 0.97,
      severe: true,
      vut_max_jerk_mps3: 2.0,
      collision: false,
      valid: true,
      measured: true,
    }),
    makeCampaignRun({
      id: 11,
      index: 2,
      state: "completed",
      queue_position: null,
      clipped: true,
      signed_pet_s: null,
      valid: false,
      measured: true,
      invalid_reasons: ["the VUT never entered the conflict area"],
    }),
  ],
  summary: makeCampaignSummary({
    p_severe_under_p: {
      value: 0.25,
      std_error: 0.1,
      ci_low: 0.05,
      ci_high: 0.45,
      confidence: 0.95,
      n: 2,
      effective_n: 1.6,
      estimator: "plain",
      interval: "normal",
      self_normalised_value: 0.3,
    },
  }),
});

describe("CampaignView", () => {
  it("shows the Table II summary and every run", async () => {
    const api = fakeApi(completed);
    render(<CampaignView api={api} campaignId={3} userRole="operator" />);
    expect((await screen.findByTestId("summary-pet-error")).textContent).toBe("0.31 ± 0.05 s");
    expect(screen.getByTestId("summary-jerk").textContent).toBe("2.10 m/s³ (2.40 m/s³)");
    expect(screen.getByTestId("summary-hausdorff").textContent).toBe("0.123 m/s");
    expect(screen.getByTestId("summary-severe").textContent).toBe("50.0 % (95 % CI 0.09–0.91)");
    expect(screen.getByTestId("summary-p-severe").textContent).toContain("0.250 ± 0.100");
    expect(screen.getByTestId("campaign-progress").textContent).toContain("2 / 2 ended");
    expect(screen.getByTestId("campaign-provenance").textContent).toContain("simulated");
    const first = screen.getByTestId("campaign-run-10").textContent ?? "";
    expect(first).toContain("-1.20");
    expect(first).toContain("-1.05"); // what the planner was told, after calibration
    expect(screen.getByTestId("campaign-spec").textContent).toContain(
      "calibrated run to run, starts spread ±12.5 m;",
    );
    expect(first).toContain("-8.7"); // the start's offset from the one ψ* asks for
    expect(first).toContain("valid");
    expect(screen.getByTestId("campaign-run-11").textContent).toContain(
      "the VUT never entered the conflict area",
    );
    expect(screen.getByTestId("campaign-run-11").textContent).toContain("✂");
    expect((screen.getByTestId("campaign-cancel") as HTMLButtonElement).disabled).toBe(true);
    // Requested ψ* of both runs, measured ψ of the one valid run, binned by 0.5 s.
    const measured = screen.getAllByTestId("pet-histogram-measured");
    expect(measured.map((b) => [b.dataset.bin, b.dataset.count])).toEqual([["-1", "1"]]);
    const requested = screen.getAllByTestId("pet-histogram-requested");
    expect(requested.reduce((n, b) => n + Number(b.dataset.count), 0)).toBe(2);
    expect(
      screen.getByTestId("pet-histogram").querySelector("svg")?.getAttribute("aria-label"),
    ).toBe("ψ* of 2 runs and measured ψ of 1, 1 of them severe");
  });

  it("says there is nothing to summarise yet and offers no report", async () => {
    render(<CampaignView api={fakeApi(makeCampaignDetail())} campaignId={3} userRole="viewer" />);
    expect(await screen.findByTestId("campaign-summary-none")).toBeTruthy();
    expect((screen.getByTestId("campaign-report-open") as HTMLButtonElement).disabled).toBe(true);
    const cancel = screen.getByTestId("campaign-cancel") as HTMLButtonElement;
    expect(cancel.disabled).toBe(true);
    expect(cancel.title).toBe("needs the operator role (you are viewer)");
  });

  it("cancels the queued runs and says which one is still running", async () => {
    const api = fakeApi(makeCampaignDetail());
    render(<CampaignView api={api} campaignId={3} userRole="operator" />);
    fireEvent.click(await screen.findByTestId("campaign-cancel"));
    expect((await screen.findByRole("status")).textContent).toBe(
      "Cancelled 1 run(s); still running: #10 (an instructor stops it)",
    );
    expect(api.cancelCampaign).toHaveBeenCalledWith(3);
  });

  it("announces a refused cancel as an alert", async () => {
    const api = fakeApi(makeCampaignDetail());
    api.cancelCampaign.mockRejectedValue(new ApiError(403, "needs the operator role"));
    render(<CampaignView api={api} campaignId={3} userRole="operator" />);
    fireEvent.click(await screen.findByTestId("campaign-cancel"));
    expect((await screen.findByRole("alert")).textContent).toBe("Cancel: needs the operator role");
    expect(screen.queryByRole("status")).toBeNull();
  });

  it("downloads the report, or opens it in the tab opened by the click", async () => {
    const api = fakeApi(completed);
    const save = vi.fn();
    const tab = { location: { href: "" }, close: vi.fn() };
    const openTab = vi.fn(() => tab as unknown as Window);
    const createObjectURL = vi.fn(() => "blob:report");
    vi.stubGlobal("URL", { ...URL, createObjectURL, revokeObjectURL: vi.fn() });
    render(
      <CampaignView api={api} campaignId={3} userRole="viewer" save={save} openTab={openTab} />,
    );
    fireEvent.click(await screen.findByTestId("campaign-report-download"));
    await waitFor(() => expect(save).toHaveBeenCalledTimes(1));
    fireEvent.click(screen.getByTestId("campaign-report-open"));
    await waitFor(() => expect(tab.location.href).toBe("blob:report"));
    expect(screen.getByTestId("campaign-report-status").textContent).toBe(
      "Report: opened campaign-3.html",
    );
    vi.unstubAllGlobals();
  });

  it("shows why the report was refused", async () => {
    const api = fakeApi(completed);
    api.campaignReport.mockRejectedValue(new ApiError(409, "nothing to report"));
    render(<CampaignView api={api} campaignId={3} userRole="viewer" save={vi.fn()} />);
    fireEvent.click(await screen.findByTestId("campaign-report-download"));
    expect((await screen.findByTestId("campaign-report-status")).textContent).toBe(
      "Report: nothing to report",
    );
  });

  it("downloads every run as OpenSCENARIO once a run has ended", async () => {
    const api = fakeApi(completed);
    const save = vi.fn();
    render(<CampaignView api={api} campaignId={3} userRole="viewer" save={save} />);
    fireEvent.click(await screen.findByTestId("campaign-xosc-download"));
    await waitFor(() => expect(save).toHaveBeenCalledTimes(1));
    expect(api.campaignOpenScenario).toHaveBeenCalledWith(3);
    expect(screen.getByTestId("campaign-report-status").textContent).toBe(
      "OpenSCENARIO: saved campaign-3-openscenario.zip",
    );
  });

  it("offers no OpenSCENARIO file before a run has ended", async () => {
    const api = fakeApi(makeCampaignDetail());
    render(<CampaignView api={api} campaignId={3} userRole="viewer" save={vi.fn()} />);
    const button = (await screen.findByTestId("campaign-xosc-download")) as HTMLButtonElement;
    expect(button.disabled).toBe(true);
  });
});

const simulated = makeCampaignDetail({
  kind: "lockstep",
  runs: [],
  simulation: {
    status: "running",
    total: 3,
    done: 1,
    running: 1,
    queued: 1,
    cancelled: 0,
    retried: 1,
    round: 1,
    rounds: 2,
    round_size: 2,
    vut: "cautious",
  },
  draws: [
    {
      index: 1,
      status: "done",
      round: 1,
      psi_target_s: -1.5,
      psi_command_s: -1.5,
      weight: 0.8,
      signed_pet_s: -1.4,
      pet_error_s: 0.1,
      risk: 0.9,
      severe: true,
      valid: true,
      attempts: 1,
      tries: 2,
    },
    {
      index: 2,
      status: "running",
      round: 1,
      psi_target_s: 1.2,
      psi_command_s: 1.2,
      weight: 1.1,
      signed_pet_s: null,
      pet_error_s: null,
      risk: null,
      severe: null,
      valid: null,
      attempts: 0,
      tries: 1,
    },
  ],
});

describe("CampaignView of a simulated campaign", () => {
  it("shows its live progress and draws, and lets an operator pause it", async () => {
    const api = Object.assign(fakeApi(simulated), {
      pauseCampaign: vi.fn().mockResolvedValue(simulated),
      resumeCampaign: vi.fn().mockResolvedValue(simulated),
    });
    render(<CampaignView api={api} campaignId={3} userRole="operator" />);
    const line = await screen.findByTestId("campaign-simulation");
    expect(line.textContent).toContain("1 / 3 runs done");
    expect(line.textContent).toContain("round 1 of 2");
    expect(line.textContent).toContain("1 run again after their worker died");
    expect(screen.getByTestId("campaign-draw-1").textContent).toContain("valid");
    expect(screen.getByTestId("campaign-draw-2").textContent).toContain("running");
    expect((screen.getByTestId("campaign-resume") as HTMLButtonElement).disabled).toBe(true);
    fireEvent.click(screen.getByTestId("campaign-pause"));
    await waitFor(() => expect(api.pauseCampaign).toHaveBeenCalledWith(3));
    expect((await screen.findByTestId("campaign-simulation-status")).textContent).toContain(
      "Paused",
    );
  });

  it("offers a viewer no control", async () => {
    render(<CampaignView api={fakeApi(simulated)} campaignId={3} userRole="viewer" />);
    await screen.findByTestId("campaign-simulation");
    for (const id of ["campaign-pause", "campaign-resume", "campaign-cancel"]) {
      expect((screen.getByTestId(id) as HTMLButtonElement).disabled).toBe(true);
    }
  });
});
