import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import { makeRunDetail } from "../test/fixtures";
import { RunDetailPanel } from "./RunDetailPanel";

describe("RunDetailPanel", () => {
  it("shows the result, the metrics and the events", () => {
    render(
      <RunDetailPanel
        run={makeRunDetail({
          id: 4,
          state: "completed",
          started_at: 1_700_000_010,
          ended_at: 1_700_000_030,
          params: { target_speed_mps: 3 },
          result: {
            min_pet_s: 2.155,
            signed_pet_s: -2.155,
            first: "t1",
            min_predicted_pet_s: 2.086,
            min_predicted_psi_s: -2.086,
            valid: true,
            invalid_reason: null,
            trigger_t_s: 1_700_000_018.4,
            end_reason: "every participant has left the conflict area",
            samples: { vut: 389, t1: 388 },
          },
          metrics: [
            { name: "min_pet_s", value: 2.155, expected: null, units: "s" },
            { name: "signed_pet_s", value: 2, expected: 2, units: "s" },
          ],
          events: [
            { at: 1_700_000_000, from_state: null, to_state: "queued", actor: "op", reason: null },
            {
              at: 1_700_000_030,
              from_state: "running",
              to_state: "completed",
              actor: "worker",
              reason: "every participant has left the conflict area",
            },
          ],
        })}
      />,
    );
    expect(screen.getByTestId("run-state").textContent).toBe("completed");
    expect(screen.getByTestId("result-min-pet").textContent).toBe("2.155 s");
    expect(screen.getByTestId("result-valid").textContent).toBe("valid");
    expect(screen.getByTestId("result-min-predicted-psi").textContent).toBe(
      "-2.086 s (target first by 2.086 s)",
    );
    expect(screen.getByText("+8.4 s")).toBeTruthy();
    expect(screen.getByText("vut: 389, t1: 388")).toBeTruthy();
    expect(screen.getByTestId("metric-min_pet_s").textContent).toContain("2.155");
    // A whole number keeps the table's precision, so 2 s reads as a measured 2.000.
    expect(screen.getByTestId("metric-signed_pet_s").textContent).toBe("signed_pet_s2.0002.000s");
    expect(screen.getByTestId("event-completed").textContent).toContain(
      "by worker: every participant has left the conflict area",
    );
    expect(screen.getByText("target_speed_mps=3")).toBeTruthy();
  });

  it("shows what the game was asked, how close it came and how its planner did", () => {
    render(
      <RunDetailPanel
        run={makeRunDetail({
          method: "troublemaker",
          state: "completed",
          result: {
            min_pet_s: 1.62,
            signed_pet_s: 1.62,
            first: "vut",
            min_predicted_pet_s: 1.9,
            target_pet_s: 2,
            psi_command_s: 2.15,
            pet_error_s: 0.38,
            planner: {
              cycles: 180,
              failed_solves: 0,
              fallbacks: 1,
              solve_ms: { median: 4.2, p99: 11.03, max: 14 },
              cycle_ms: { median: 6.5, p99: 15, max: 22.4 },
              strategies: { rush: 150, yield: 30 },
              final_strategy: "rush",
              last_failure: null,
            },
          },
        })}
      />,
    );
    expect(screen.getByTestId("result-target-pet").textContent).toBe("2.000 s");
    expect(screen.getByTestId("result-pet-error").textContent).toBe("0.380 s");
    expect(screen.getByTestId("result-psi-command").textContent).toBe("2.150 s");
    expect(screen.getByTestId("result-strategies").textContent).toBe(
      "rush 150, yield 30; last rush",
    );
    expect(screen.getByTestId("result-cycle-ms").textContent).toBe("6.5 / 15.0 / 22.4 ms");
    expect(screen.getByText("0 / 1")).toBeTruthy();
  });

  it("shows no calibrated aim when the game was told ψ* itself", () => {
    render(
      <RunDetailPanel
        run={makeRunDetail({
          method: "troublemaker",
          result: {
            min_pet_s: 2,
            signed_pet_s: -2,
            first: "t1",
            min_predicted_pet_s: null,
            target_pet_s: -2,
            psi_command_s: -2,
            pet_error_s: 0,
          },
        })}
      />,
    );
    expect(screen.getByTestId("result-target-pet").textContent).toBe("-2.000 s");
    expect(screen.queryByTestId("result-psi-command")).toBeNull();
  });

  it("has no game rows for a baseline run", () => {
    render(
      <RunDetailPanel
        run={makeRunDetail({
          result: { min_pet_s: 2, signed_pet_s: -2, first: "t1", min_predicted_pet_s: null },
        })}
      />,
    );
    expect(screen.queryByTestId("result-target-pet")).toBeNull();
  });

  it("says why a run is invalid, and when there is no result", () => {
    const { unmount } = render(
      <RunDetailPanel
        run={makeRunDetail({
          result: {
            min_pet_s: null,
            signed_pet_s: null,
            first: null,
            min_predicted_pet_s: null,
            valid: false,
            invalid_reason: "a vehicle never passed through the conflict area",
          },
        })}
      />,
    );
    expect(screen.getByTestId("result-valid").textContent).toBe(
      "invalid: a vehicle never passed through the conflict area",
    );
    unmount();
    render(<RunDetailPanel run={makeRunDetail()} />);
    expect(screen.getByText("No result (yet).")).toBeTruthy();
    expect(screen.getByText("No metrics recorded.")).toBeTruthy();
  });

  it("says loudly that a standoff at the conflict area happened, and how it ended", () => {
    const result = {
      min_pet_s: null,
      signed_pet_s: null,
      first: null,
      min_predicted_pet_s: null,
      valid: false,
      invalid_reason: "standoff at the conflict area (t1 yield, unresolved)",
      standoff: {
        t1: {
          action: "yield",
          began_at_s: 15.6,
          decided_at_s: 17.2,
          resolved_at_s: null,
          unresolved_at_s: 22.3,
          released_at_s: null,
        },
      },
      standoff_resolved_at_s: null,
    };
    const { unmount } = render(<RunDetailPanel run={makeRunDetail({ result })} />);
    expect(screen.getByRole("alert").textContent).toBe(
      "standoff at the conflict area: both at rest from 15.6 s, target t1 chose to yield at" +
        " 17.2 s; unresolved at 22.3 s, run stopped",
    );
    unmount();
    const resolved = {
      ...result,
      standoff: { t1: { ...result.standoff.t1, resolved_at_s: 20.5, unresolved_at_s: null } },
    };
    const second = render(<RunDetailPanel run={makeRunDetail({ result: resolved })} />);
    expect(screen.getByTestId("result-standoff").textContent).toContain("resolved at 20.5 s");
    second.unmount();
    render(
      <RunDetailPanel
        run={makeRunDetail({ result: { ...result, standoff: null, valid: true } })}
      />,
    );
    expect(screen.queryByRole("alert")).toBeNull();
  });
});
