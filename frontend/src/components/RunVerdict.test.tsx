import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import type { Run } from "../api/types";
import { RunVerdict } from "./RunVerdict";

function run(overrides: Partial<Run> = {}): Run {
  return {
    id: 7,
    scenario_key: "left-turn",
    method: "baseline",
    params: {},
    state: "completed",
    queue_position: null,
    created_by: "o1",
    created_at: 1_700_000_000,
    armed_at: null,
    started_at: 1_700_000_010,
    ended_at: 1_700_000_040,
    result: null,
    abort_reason: null,
    campaign_id: null,
    psi_target_s: null,
    weight: null,
    psi_command_s: null,
    verdict: null,
    verdict_comment: null,
    verdict_by: null,
    verdict_at: null,
    ...overrides,
  };
}

describe("RunVerdict", () => {
  it("saves a verdict and a comment", async () => {
    const setVerdict = vi.fn().mockResolvedValue(run({ verdict: "fail", verdict_by: "otto" }));
    render(<RunVerdict api={{ setVerdict }} run={run()} />);
    expect(screen.getByTestId("run-verdict-stored").textContent).toBe("Not judged yet.");
    fireEvent.click(screen.getByTestId("verdict-fail"));
    fireEvent.change(screen.getByTestId("verdict-comment"), { target: { value: "  t1 late  " } });
    fireEvent.click(screen.getByTestId("verdict-save"));
    await waitFor(() =>
      expect(screen.getByTestId("verdict-status").textContent).toBe("saved: fail (otto)"),
    );
    expect(setVerdict).toHaveBeenCalledWith(7, "fail", "t1 late");
  });

  it("shows the stored verdict and the backend's refusal", async () => {
    const setVerdict = vi.fn().mockRejectedValue(new ApiError(403, "needs the operator role"));
    render(
      <RunVerdict
        api={{ setVerdict }}
        run={run({
          verdict: "pass",
          verdict_comment: "clean",
          verdict_by: "otto",
          verdict_at: 1_700_000_100,
        })}
      />,
    );
    expect(screen.getByTestId("run-verdict-stored").textContent).toContain("pass: clean — otto");
    expect((screen.getByTestId("verdict-pass") as HTMLInputElement).checked).toBe(true);
    fireEvent.click(screen.getByTestId("verdict-save"));
    await waitFor(() =>
      expect(screen.getByTestId("verdict-status").textContent).toBe("needs the operator role"),
    );
  });

  it("waits for the run to end", () => {
    render(<RunVerdict api={{ setVerdict: vi.fn() }} run={run({ state: "running" })} />);
    expect(screen.getByTestId("run-verdict").textContent).toContain("once the run has ended");
    expect(screen.queryByTestId("verdict-save")).toBeNull();
  });
});
