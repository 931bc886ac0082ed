import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { ApiError } from "../api/client";
import { makeField, makeRun } from "../test/fixtures";
import { LiveControls } from "./LiveControls";

const button = (id: string) => screen.getByTestId(id) as HTMLButtonElement;

describe("LiveControls", () => {
  it("starts an armed run and stops a running one", async () => {
    const onAction = vi.fn().mockResolvedValue(undefined);
    const { rerender } = render(
      <LiveControls
        run={makeRun({ id: 3, state: "armed" })}
        field={makeField()}
        userRole="instructor"
        onAction={onAction}
        onReset={vi.fn()}
        onConfirm={vi.fn()}
      />,
    );
    expect(button("live-stop").disabled).toBe(true);
    fireEvent.click(button("live-start"));
    await waitFor(() => expect(onAction).toHaveBeenCalledWith(3, "start"));
    rerender(
      <LiveControls
        run={makeRun({ id: 3, state: "running" })}
        field={makeField()}
        userRole="instructor"
        onAction={onAction}
        onReset={vi.fn()}
        onConfirm={vi.fn()}
      />,
    );
    await waitFor(() => expect(button("live-stop").disabled).toBe(false));
    expect(button("live-start").disabled).toBe(true);
  });

  it("offers Reset only while an e-stop is latched, to instructors", async () => {
    const onReset = vi.fn().mockResolvedValue(undefined);
    const { rerender } = render(
      <LiveControls
        run={null}
        field={makeField()}
        userRole="admin"
        onAction={vi.fn()}
        onReset={onReset}
        onConfirm={vi.fn()}
      />,
    );
    expect(button("field-reset").disabled).toBe(true);
    rerender(
      <LiveControls
        run={null}
        field={makeField({ estop_latched: true, state: "estopped" })}
        userRole="admin"
        onAction={vi.fn()}
        onReset={onReset}
        onConfirm={vi.fn()}
      />,
    );
    fireEvent.click(button("field-reset"));
    await waitFor(() => expect(onReset).toHaveBeenCalledTimes(1));
    rerender(
      <LiveControls
        run={null}
        field={makeField({ estop_latched: true })}
        userRole="operator"
        onAction={vi.fn()}
        onReset={onReset}
        onConfirm={vi.fn()}
      />,
    );
    expect(button("field-reset").disabled).toBe(true);
    expect(button("field-reset").title).toContain("needs the instructor role");
  });

  it("offers the go only while the field is on hold and not latched, to instructors", async () => {
    const onConfirm = vi.fn().mockResolvedValue(undefined);
    const held = makeField({ state: "hold", hold_reason: "after the emergency stop by o1" });
    const { rerender } = render(
      <LiveControls
        run={null}
        field={makeField({ estop_latched: true, hold_reason: "after the emergency stop by o1" })}
        userRole="instructor"
        onAction={vi.fn()}
        onReset={vi.fn()}
        onConfirm={onConfirm}
      />,
    );
    expect(button("field-confirm").disabled).toBe(true);
    expect(button("field-confirm").title).toContain("Reset the e-stop first");
    rerender(
      <LiveControls
        run={null}
        field={held}
        userRole="instructor"
        onAction={vi.fn()}
        onReset={vi.fn()}
        onConfirm={onConfirm}
      />,
    );
    expect(button("field-confirm").title).toContain("after the emergency stop by o1");
    fireEvent.click(button("field-confirm"));
    await waitFor(() => expect(onConfirm).toHaveBeenCalledTimes(1));
    rerender(
      <LiveControls
        run={null}
        field={held}
        userRole="operator"
        onAction={vi.fn()}
        onReset={vi.fn()}
        onConfirm={onConfirm}
      />,
    );
    expect(button("field-confirm").disabled).toBe(true);
  });

  it("shows the backend's refusal", async () => {
    const onAction = vi.fn().mockRejectedValue(new ApiError(409, "t1 is not at its start pose"));
    render(
      <LiveControls
        run={makeRun({ id: 8, state: "armed" })}
        field={makeField()}
        userRole="instructor"
        onAction={onAction}
        onReset={vi.fn()}
        onConfirm={vi.fn()}
      />,
    );
    fireEvent.click(button("live-start"));
    expect((await screen.findByRole("alert")).textContent).toBe(
      "Start run #8: t1 is not at its start pose",
    );
  });
});
