import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import type { RunState } from "../api/types";
import { makeRun } from "../test/fixtures";
import { moved, QueuePanel } from "./QueuePanel";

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

describe("QueuePanel reorder", () => {
  const runs = [
    makeRun({ id: 1, state: "armed", queue_position: 1 }),
    makeRun({ id: 2, state: "queued", queue_position: 2 }),
    makeRun({ id: 3, state: "queued", queue_position: 3 }),
    makeRun({ id: 4, state: "queued", queue_position: 4 }),
  ];

  it("moves a queued run and sends every queued id in the new order", async () => {
    const onReorder = vi.fn().mockResolvedValue(undefined);
    render(<QueuePanel runs={runs} error={null} onAction={vi.fn()} onReorder={onReorder} />);
    fireEvent.click(button("up-4"));
    await waitFor(() => expect(onReorder).toHaveBeenCalledWith([2, 4, 3]));
    fireEvent.click(button("down-2"));
    await waitFor(() => expect(onReorder).toHaveBeenLastCalledWith([3, 2, 4]));
  });

  it("offers no reorder for armed runs and none past the ends", () => {
    render(<QueuePanel runs={runs} error={null} onAction={vi.fn()} onReorder={vi.fn()} />);
    expect(screen.queryByTestId("up-1")).toBeNull();
    expect(button("up-2").disabled).toBe(true);
    expect(button("down-4").disabled).toBe(true);
    expect(button("down-3").disabled).toBe(false);
  });

  it("shows why a reorder was refused", async () => {
    const onReorder = vi
      .fn()
      .mockRejectedValue(new ApiError(409, "the queue has changed: give every queued run once"));
    render(<QueuePanel runs={runs} error={null} onAction={vi.fn()} onReorder={onReorder} />);
    fireEvent.click(button("down-3"));
    expect((await screen.findByTestId("queue-error")).textContent).toBe(
      "Move run #3: the queue has changed: give every queued run once",
    );
  });

  it("disables what the role does not allow, and says why", () => {
    render(
      <QueuePanel
        runs={runs}
        error={null}
        onAction={vi.fn()}
        onReorder={vi.fn()}
        userRole="operator"
      />,
    );
    expect(button("start-1").disabled).toBe(true);
    expect(button("start-1").title).toBe("needs the instructor role (you are operator)");
    expect(button("cancel-1").disabled).toBe(false);
    expect(button("down-2").disabled).toBe(false);
  });
});

describe("moved", () => {
  it("swaps with the neighbour, or leaves the order alone at the ends", () => {
    expect(moved([1, 2, 3], 0, 1)).toEqual([2, 1, 3]);
    const ids = [1, 2, 3];
    expect(moved(ids, 0, -1)).toBe(ids);
    expect(moved(ids, 2, 1)).toBe(ids);
  });
});
