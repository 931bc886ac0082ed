import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import type { RunState } from "../api/types";
import { makeRun } from "../test/fixtures";
import { QueuePanel } from "./QueuePanel";

const button = (id: string) => screen.getByTestId(id) as HTMLButtonElement;

describe("QueuePanel", () => {
  it.each<[RunState, boolean, boolean, boolean]>([
    ["queued", false, false, true],
    ["armed", true, false, true],
    ["running", false, true, false],
  ])("a %s run: start %s, stop %s, cancel %s", (state, start, stop, cancel) => {
    render(<QueuePanel runs={[makeRun({ id: 9, state })]} error={null} onAction={vi.fn()} />);
    expect(button("start-9").disabled).toBe(!start);
    expect(button("stop-9").disabled).toBe(!stop);
    expect(button("cancel-9").disabled).toBe(!cancel);
  });

  it("shows every run in queue order with its position", () => {
    render(
      <QueuePanel
        runs={[
          makeRun({ id: 3, state: "running", queue_position: 0 }),
          makeRun({ id: 4, state: "queued", queue_position: 1 }),
        ]}
        error={null}
        onAction={vi.fn()}
      />,
    );
    const rows = screen.getAllByTestId(/^queue-run-/);
    expect(rows.map((r) => r.dataset.testid)).toEqual(["queue-run-3", "queue-run-4"]);
    expect(rows[1]?.textContent).toContain("queued");
  });

  it("sends the action for the clicked run", async () => {
    const onAction = vi.fn().mockResolvedValue(undefined);
    render(
      <QueuePanel runs={[makeRun({ id: 2, state: "armed" })]} error={null} onAction={onAction} />,
    );
    fireEvent.click(button("start-2"));
    await waitFor(() => expect(button("start-2").disabled).toBe(false));
    expect(onAction).toHaveBeenCalledWith(2, "start");
  });

  it("shows the backend's reason when an action is refused", async () => {
    const onAction = vi.fn().mockRejectedValue(new ApiError(409, "field is estopped"));
    render(
      <QueuePanel runs={[makeRun({ id: 5, state: "armed" })]} error={null} onAction={onAction} />,
    );
    fireEvent.click(button("start-5"));
    expect((await screen.findByTestId("queue-error")).textContent).toBe(
      "Start run #5: field is estopped",
    );
  });

  it("disables all buttons while an action is in flight", async () => {
    let finish: () => void = () => {};
    const onAction = vi.fn(() => new Promise<void>((resolve) => (finish = resolve)));
    render(
      <QueuePanel
        runs={[makeRun({ id: 1, state: "armed" }), makeRun({ id: 2, state: "queued" })]}
        error={null}
        onAction={onAction}
      />,
    );
    fireEvent.click(button("start-1"));
    expect(button("cancel-2").disabled).toBe(true);
    finish();
    await waitFor(() => expect(button("cancel-2").disabled).toBe(false));
  });
});
