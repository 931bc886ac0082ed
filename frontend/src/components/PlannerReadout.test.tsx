import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import type { PlannerMessage } from "../api/types";
import { LiveStore } from "../live/store";
import { PlannerReadout } from "./PlannerReadout";

/** Table I's m = n = 6 s, as the API gives them for the left turn. */
const TABLE_I = { m_s: 6, n_s: 6 };

function storeWith(frames: Partial<PlannerMessage>[], now = 1000) {
  const store = new LiveStore(() => now);
  frames.forEach((f, i) => {
    store.ingest({
      type: "planner",
      run_id: 2,
      participant: "t1",
      t: 100 + i * 0.1,
      predicted_pet_s: 1,
      predicted_psi_s: 1,
      strategy: "rush",
      plan: [],
      cycle_ms: 20,
      alarm: null,
      ...f,
    });
  });
  return store;
}

describe("PlannerReadout", () => {
  it("turns the predicted PET into a risk, severe above 0.85", () => {
    render(
      <PlannerReadout risk={TABLE_I} store={storeWith([{ predicted_psi_s: 1.2 }])} now={1000} />,
    );
    const gauge = screen.getByTestId("risk-gauge");
    // r(1.2) = 1 − 1.44/36 = 0.96
    expect(gauge.dataset.risk).toBe("0.960");
    expect(gauge.dataset.level).toBe("severe");
    expect(gauge.textContent).toContain("SEVERE");
    expect(screen.getByTestId("predicted-pet").textContent).toBe("1.20 s");
    expect(screen.getByTestId("strategy").textContent).toBe("t1: rush");
  });

  it("shows the requested ψ* next to the prediction, for the game only", () => {
    const { unmount } = render(
      <PlannerReadout
        risk={TABLE_I}
        store={storeWith([{ predicted_psi_s: 1.8 }])}
        now={1000}
        targetPetS={2}
      />,
    );
    expect(screen.getByTestId("requested-pet").textContent).toBe(
      " (ψ* 2.00 s: VUT first by 2.00 s)",
    );
    unmount();
    render(
      <PlannerReadout risk={TABLE_I} store={storeWith([{ predicted_psi_s: 1.8 }])} now={1000} />,
    );
    expect(screen.queryByTestId("requested-pet")).toBeNull();
  });

  it("says what the game was told when a campaign's calibration moved it off ψ*", () => {
    render(
      <PlannerReadout
        risk={TABLE_I}
        store={storeWith([{ predicted_psi_s: -1.8 }])}
        now={1000}
        targetPetS={-1.5}
        commandPetS={-1.79}
      />,
    );
    expect(screen.getByTestId("requested-pet").textContent).toBe(
      " (ψ* -1.50 s: target first by 1.50 s, aimed at -1.79 s)",
    );
  });

  it("shows the signed ψ, not the unsigned PET, on ψ*'s scale, with who passes first", () => {
    // A target-first run 0.05 s off ψ* = −2 s: the worker's unsigned PET is +2.05 s.
    render(
      <PlannerReadout
        risk={{ m_s: 8, n_s: 4 }}
        store={storeWith([{ predicted_pet_s: 2.05, predicted_psi_s: -2.05 }])}
        now={1000}
        targetPetS={-2}
      />,
    );
    expect(screen.getByTestId("predicted-pet").textContent).toBe("-2.05 s");
    expect(screen.getByTestId("predicted-who").textContent).toBe("target first by 2.05 s");
    expect(screen.getByTestId("requested-pet").textContent).toContain("target first by 2.00 s");
    // The risk of ψ, not of |ψ|: with m ≠ n they differ (r(−2.05) = 1, r(2.05) = 0.612).
    expect(screen.getByTestId("risk-gauge").dataset.risk).toBe("1.000");
  });

  it("is not severe for a comfortable PET, and empty without a prediction", () => {
    const { unmount } = render(
      <PlannerReadout risk={TABLE_I} store={storeWith([{ predicted_psi_s: -5 }])} now={1000} />,
    );
    expect(screen.getByTestId("risk-gauge").dataset.level).toBe("low");
    unmount();
    render(
      <PlannerReadout risk={TABLE_I} store={storeWith([{ predicted_psi_s: null }])} now={1000} />,
    );
    expect(screen.getByTestId("risk-gauge").dataset.risk).toBe("");
    expect(screen.getByTestId("predicted-pet").textContent).toBe("—");
  });

  it("summarises the planner's cycle times against the 100 ms budget", () => {
    const store = storeWith([{ cycle_ms: 10 }, { cycle_ms: 30 }, { cycle_ms: 140 }]);
    render(<PlannerReadout risk={TABLE_I} store={store} now={1000} />);
    const timing = screen.getByTestId("planner-timing");
    expect(timing.textContent).toContain("cycle 140 ms");
    expect(timing.textContent).toContain("max 140 / 100 ms");
    expect(timing.textContent).toContain("1 over budget");
    expect(timing.className).toBe("late");
  });

  it("shows the planner's alarm as an alert, and nothing once it is gone", () => {
    const text = "standoff at the conflict area: target t1 yields";
    const { unmount } = render(
      <PlannerReadout risk={TABLE_I} store={storeWith([{}, { alarm: text }])} now={1000} />,
    );
    const alert = screen.getByRole("alert");
    expect(alert.textContent).toBe(text);
    expect(alert.dataset.testid).toBe("planner-alarm");
    unmount();
    render(
      <PlannerReadout
        risk={TABLE_I}
        store={storeWith([{ alarm: text }, { alarm: null }])}
        now={1000}
      />,
    );
    expect(screen.queryByRole("alert")).toBeNull();
  });

  it("keeps the alarm of a run the standoff ended in view after the planner went quiet", () => {
    const text =
      "standoff at the conflict area: target t1 yielded, the VUT did not take the way; run stopped";
    render(<PlannerReadout risk={TABLE_I} store={storeWith([{ alarm: text }], 1000)} now={1010} />);
    expect(screen.getByTestId("planner").className).toContain("stale");
    expect(screen.getByRole("alert").textContent).toBe(text);
  });

  it("greys out with its age when the planner goes quiet", () => {
    const store = storeWith([{}], 1000);
    render(<PlannerReadout risk={TABLE_I} store={store} now={1003} />);
    expect(screen.getByTestId("planner").className).toContain("stale");
    expect(screen.getByTestId("planner").textContent).toContain("stale 3.0 s");
    expect(screen.getByTestId("risk-gauge").dataset.level).toBe("none");
  });
});
