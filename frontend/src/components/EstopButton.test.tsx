import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import type { Estop } from "../api/types";
import { EstopButton, estopProgress } from "./EstopButton";

function makeEstop(overrides: Partial<Estop> = {}): Estop {
  return {
    key: "k1",
    at: 1000,
    actor: "v1",
    role: "viewer",
    confirmed: false,
    confirmed_at: null,
    alarm: null,
    active: true,
    participants: [
      { id: "vut", sent_at: 1000, sends: 1, acked_at: 1000.004, refused: null },
      { id: "t1", sent_at: 1000, sends: 3, acked_at: null, refused: null },
    ],
    ...overrides,
  };
}

describe("EstopButton", () => {
  it("sends on one click, for any logged-in role, and shows who has acknowledged", async () => {
    const onEstop = vi.fn().mockResolvedValue(undefined);
    const { rerender } = render(<EstopButton onEstop={onEstop} estop={null} latched={false} />);
    fireEvent.click(screen.getByTestId("estop"));
    await waitFor(() => expect(onEstop).toHaveBeenCalledTimes(1));
    rerender(<EstopButton onEstop={onEstop} estop={makeEstop()} latched={true} />);
    expect(screen.getByTestId("estop").dataset.latched).toBe("true");
    expect(screen.getByTestId("estop").textContent).toContain("latched");
    expect(screen.getByTestId("estop-progress").textContent).toBe("sent to 2, acknowledged by 1");
    rerender(
      <EstopButton
        onEstop={onEstop}
        estop={makeEstop({ confirmed: true, confirmed_at: 1000.012 })}
        latched={true}
      />,
    );
    expect(screen.getByTestId("estop-progress").textContent).toBe("confirmed by all 2 in 12 ms");
    expect(screen.getByTestId("estop-progress").dataset.confirmed).toBe("true");
  });

  it("raises the backend's alarm when a participant stays silent", () => {
    render(
      <EstopButton
        onEstop={vi.fn()}
        estop={makeEstop({ alarm: "e-stop not acknowledged: t1 silent for 300 ms (3 sent)" })}
        latched={true}
      />,
    );
    expect(screen.getByRole("alert").textContent).toContain("NOT CONFIRMED");
    expect(screen.getByRole("alert").textContent).toContain("t1 silent");
  });

  it("forgets an e-stop once the latch was reset", () => {
    render(<EstopButton onEstop={vi.fn()} estop={makeEstop({ active: false })} latched={false} />);
    expect(screen.queryByTestId("estop-progress")).toBeNull();
  });

  it("says when sending failed, and when logged out that nothing was sent", async () => {
    const onEstop = vi.fn().mockRejectedValue(new ApiError(503, "broker unreachable"));
    const { rerender } = render(<EstopButton onEstop={onEstop} estop={null} latched={false} />);
    fireEvent.click(screen.getByTestId("estop"));
    await waitFor(() => expect(screen.getByRole("alert").textContent).toContain("FAILED"));
    rerender(<EstopButton onEstop={null} estop={null} latched={false} />);
    fireEvent.click(screen.getByTestId("estop"));
    await waitFor(() =>
      expect(screen.getByRole("alert").textContent).toBe("NOT SENT: log in first"),
    );
  });

  it("counts a refusal as not acknowledged", () => {
    const estop = makeEstop({
      participants: [{ id: "t1", sent_at: 1, sends: 1, acked_at: 1.01, refused: "no brakes" }],
    });
    expect(estopProgress(estop)).toBe("sent to 1, acknowledged by 0");
  });
});
