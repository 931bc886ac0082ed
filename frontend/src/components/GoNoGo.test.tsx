import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import type { GoNoGo, ParticipantGo } from "../api/types";
import { GoNoGoPanel } from "./GoNoGo";

const NAMES = ["online", "rtk_fixed", "fresh", "start_pose", "link", "clock", "geofence"] as const;

function participant(
  id: string,
  red: Partial<Record<(typeof NAMES)[number], string>> = {},
): ParticipantGo {
  const checks = NAMES.map((name) => ({ name, ok: !red[name], reason: red[name] ?? null }));
  const first = checks.find((c) => !c.ok);
  return { id, ok: !first, reason: first?.reason ?? null, checks };
}

function gonogo(overrides: Partial<GoNoGo> = {}): GoNoGo {
  return {
    run_id: 12,
    generation: 4,
    go: true,
    reason: null,
    required: true,
    confirmed: false,
    confirmed_by: null,
    confirmed_at: null,
    participants: [participant("vut"), participant("t1")],
    ...overrides,
  };
}

describe("GoNoGoPanel", () => {
  it("shows every check per participant and each red one's reason", () => {
    const red = participant("t1", {
      geofence: "t1: 28.0 m outside its geofence",
      rtk_fixed: "t1: positioning fix is rtk_float",
    });
    render(
      <GoNoGoPanel
        gonogo={gonogo({ go: false, reason: red.reason, participants: [participant("vut"), red] })}
        userRole="instructor"
        onConfirm={vi.fn()}
      />,
    );
    expect(screen.getByTestId("gonogo-verdict").textContent).toContain("NO-GO for run #12");
    expect(screen.getByTestId("gonogo-t1-geofence").textContent).toBe("✗");
    expect(screen.getByTestId("gonogo-t1-geofence").title).toBe("t1: 28.0 m outside its geofence");
    expect(screen.getByTestId("gonogo-vut-geofence").textContent).toBe("✓");
    expect(screen.getByTestId("gonogo-reasons").textContent).toContain(
      "t1: positioning fix is rtk_float",
    );
    expect((screen.getByTestId("gonogo-confirm") as HTMLButtonElement).disabled).toBe(true);
  });

  it("confirms the generation on screen, and says why the backend refused", async () => {
    const onConfirm = vi
      .fn()
      .mockRejectedValueOnce(
        new ApiError(
          409,
          "the go/no-go changed since you looked (now 5, you saw 4): look at it again",
        ),
      );
    render(<GoNoGoPanel gonogo={gonogo()} userRole="instructor" onConfirm={onConfirm} />);
    fireEvent.click(screen.getByTestId("gonogo-confirm"));
    await waitFor(() =>
      expect(screen.getByTestId("gonogo-error").textContent).toContain("changed since you looked"),
    );
    expect(onConfirm).toHaveBeenCalledWith(12, 4);
  });

  it("lets only an instructor confirm, and shows who confirmed", () => {
    const { rerender } = render(
      <GoNoGoPanel gonogo={gonogo()} userRole="operator" onConfirm={vi.fn()} />,
    );
    expect((screen.getByTestId("gonogo-confirm") as HTMLButtonElement).disabled).toBe(true);
    expect(screen.getByTestId("gonogo-confirm").title).toContain("instructor");
    rerender(
      <GoNoGoPanel
        gonogo={gonogo({ confirmed: true, confirmed_by: "ines", confirmed_at: 1_700_000_000 })}
        userRole="instructor"
        onConfirm={vi.fn()}
      />,
    );
    expect(screen.queryByTestId("gonogo-confirm")).toBeNull();
    expect(screen.getByTestId("gonogo-verdict").textContent).toContain("confirmed by ines");
  });

  it("shows nothing when no run waits to arm", () => {
    const { container } = render(<GoNoGoPanel gonogo={gonogo({ run_id: null, go: false })} />);
    expect(container.textContent).toBe("");
  });
});
