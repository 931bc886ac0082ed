import { fireEvent, render, screen } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import type { Scenario } from "../api/types";
import { makeCampaignDetail, makeCampaignRun } from "../test/fixtures";
import { CampaignForm, type CampaignInputs, campaignRequest } from "./CampaignForm";

const scenario: Scenario = {
  key: "left-turn",
  name: "Unprotected left turn",
  description: "",
  methods: ["baseline", "troublemaker"],
  parameters: [],
  participants: [],
  risk: { m_s: 6, n_s: 6 },
};

const inputs = (patch: Partial<CampaignInputs> = {}): CampaignInputs => ({
  scenario_key: "left-turn",
  method: "baseline",
  sampling: "proposal",
  pet_s: "",
  proposal_mean_s: "",
  proposal_std_s: "",
  runs: "20",
  seed: "0",
  calibrate: true,
  start_spread_m: "",
  where: "field",
  vut: "nominal",
  round_size: "10",
  ...patch,
});

describe("campaignRequest", () => {
  it("sends a simulation's VUT and round size, and allows it more runs than the field", () => {
    const built = campaignRequest(
      inputs({ where: "simulation", runs: "2000", vut: "assertive", round_size: "20" }),
    );
    expect(built).toMatchObject({
      request: { where: "simulation", runs: 2000, vut: "assertive", round_size: 20 },
    });
    expect(campaignRequest(inputs({ runs: "2000" }))).toEqual({
      error: "Runs: a whole number from 1 to 200",
    });
    expect(campaignRequest(inputs({ where: "simulation", round_size: "0" }))).toEqual({
      error: "Round size: a whole number of draws from 1 to 1000",
    });
    const field = campaignRequest(inputs());
    expect("request" in field && "where" in field.request).toBe(false);
  });

  it("sends only what the sampling mode uses", () => {
    expect(campaignRequest(inputs({ pet_s: "1.0", proposal_std_s: "2" }))).toEqual({
      request: {
        scenario_key: "left-turn",
        method: "baseline",
        sampling: "proposal",
        runs: 20,
        seed: 0,
        calibrate: true,
        start_spread_m: 0,
        proposal_std_s: 2,
      },
    });
    expect(
      campaignRequest(inputs({ sampling: "fixed", pet_s: "-1.5", proposal_std_s: "2" })),
    ).toEqual({
      request: {
        scenario_key: "left-turn",
        method: "baseline",
        sampling: "fixed",
        runs: 20,
        seed: 0,
        calibrate: true,
        start_spread_m: 0,
        pet_s: -1.5,
      },
    });
    expect(campaignRequest(inputs({ sampling: "naturalistic", pet_s: "3" }))).toEqual({
      request: {
        scenario_key: "left-turn",
        method: "baseline",
        sampling: "naturalistic",
        runs: 20,
        seed: 0,
        calibrate: true,
        start_spread_m: 0,
      },
    });
  });

  it("names the first problem", () => {
    expect(campaignRequest(inputs({ sampling: "fixed" }))).toEqual({
      error: "ψ*: fixed sampling needs the PET every run asks for",
    });
    expect(campaignRequest(inputs({ runs: "201" }))).toEqual({
      error: "Runs: a whole number from 1 to 200",
    });
    expect(campaignRequest(inputs({ runs: "2.5" }))).toEqual({
      error: "Runs: a whole number from 1 to 200",
    });
    expect(campaignRequest(inputs({ seed: "-1" }))).toEqual({
      error: "Seed: a whole number from 0 to 2147483647",
    });
    expect(campaignRequest(inputs({ proposal_std_s: "0" }))).toEqual({
      error: "Proposal std: from 0.05 to 30 s",
    });
    for (const bad of ["-1", "30.5", "wide"]) {
      expect(campaignRequest(inputs({ start_spread_m: bad }))).toEqual({
        error: "Start spread: metres from 0 to 30",
      });
    }
  });
});

describe("CampaignForm", () => {
  it("schedules a fixed-ψ* campaign and says which runs were queued", async () => {
    const onCreate = vi.fn().mockResolvedValue(
      makeCampaignDetail({
        id: 4,
        runs: [makeCampaignRun({ id: 21 }), makeCampaignRun({ id: 22, index: 2 })],
      }),
    );
    render(<CampaignForm scenarios={[scenario]} onCreate={onCreate} />);
    expect(screen.queryByTestId("campaign-pet")).toBeNull();
    fireEvent.change(screen.getByTestId("campaign-sampling"), { target: { value: "fixed" } });
    fireEvent.change(screen.getByTestId("campaign-method"), { target: { value: "troublemaker" } });
    fireEvent.change(screen.getByTestId("campaign-pet"), { target: { value: "-1.5" } });
    fireEvent.change(screen.getByTestId("campaign-runs"), { target: { value: "2" } });
    fireEvent.change(screen.getByTestId("campaign-seed"), { target: { value: "9" } });
    fireEvent.click(screen.getByTestId("campaign-calibrate"));
    fireEvent.change(screen.getByTestId("campaign-start-spread"), { target: { value: "12.5" } });
    fireEvent.click(screen.getByTestId("campaign-schedule"));
    expect((await screen.findByRole("status")).textContent).toBe(
      "Campaign #4: runs #21–#22 queued open",
    );
    expect(onCreate).toHaveBeenCalledWith({
      scenario_key: "left-turn",
      method: "troublemaker",
      sampling: "fixed",
      runs: 2,
      seed: 9,
      calibrate: false,
      start_spread_m: 12.5,
      pet_s: -1.5,
    });
    expect(screen.getByTestId("campaign-created-link").getAttribute("href")).toBe("#/campaigns/4");
  });

  it("shows the backend's refusal, and nothing is sent for a bad input", async () => {
    const onCreate = vi.fn().mockRejectedValue(new ApiError(422, "pet_s: only used with ..."));
    render(<CampaignForm scenarios={[scenario]} onCreate={onCreate} />);
    fireEvent.change(screen.getByTestId("campaign-runs"), { target: { value: "0" } });
    fireEvent.click(screen.getByTestId("campaign-schedule"));
    expect((await screen.findByRole("alert")).textContent).toBe(
      "Runs: a whole number from 1 to 200",
    );
    expect(onCreate).not.toHaveBeenCalled();
    fireEvent.change(screen.getByTestId("campaign-runs"), { target: { value: "3" } });
    fireEvent.click(screen.getByTestId("campaign-schedule"));
    expect((await screen.findByText("pet_s: only used with ...")).getAttribute("role")).toBe(
      "alert",
    );
  });

  it("is not offered to a viewer", () => {
    render(<CampaignForm scenarios={[scenario]} onCreate={vi.fn()} userRole="viewer" />);
    const button = screen.getByTestId("campaign-schedule") as HTMLButtonElement;
    expect(button.disabled).toBe(true);
    expect(button.title).toBe("needs the operator role (you are viewer)");
  });
});
