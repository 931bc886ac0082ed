import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import { makeRun } from "../test/fixtures";
import { RunsHistory } from "./RunsHistory";

describe("RunsHistory", () => {
  it("shows the measured PET, or a dash when there is none", () => {
    render(
      <RunsHistory
        error={null}
        runs={[
          makeRun({
            id: 12,
            state: "completed",
            result: {
              min_pet_s: 2.414,
              signed_pet_s: -2.414,
              first: "t1",
              min_predicted_pet_s: 1.9,
              min_predicted_psi_s: -1.9,
            },
          }),
          makeRun({
            id: 11,
            state: "aborted",
            abort_reason: "target t1: no state for 600 ms",
            result: { min_pet_s: null, signed_pet_s: null, first: null, min_predicted_pet_s: null },
          }),
          makeRun({ id: 10, state: "cancelled" }),
        ]}
      />,
    );
    expect(screen.getByTestId("run-result-12").textContent).toBe("PET 2.41 s");
    expect(screen.getByTestId("run-result-11").textContent).toBe("PET —");
    expect(screen.getByTestId("run-result-10").textContent).toBe("PET —");
    expect(screen.getByTestId("run-11").textContent).toContain("target t1: no state for 600 ms");
    // The closest prediction signed, as ψ* is (the unsigned 1.9 s would read as VUT first).
    expect(screen.getByTestId("run-12").textContent).toContain("-1.90 s");
  });

  it("keeps the order it is given (newest first from the backend)", () => {
    render(<RunsHistory error={null} runs={[makeRun({ id: 3 }), makeRun({ id: 1 })]} />);
    expect(screen.getAllByTestId(/^run-\d+$/).map((r) => r.dataset.testid)).toEqual([
      "run-3",
      "run-1",
    ]);
  });
});
