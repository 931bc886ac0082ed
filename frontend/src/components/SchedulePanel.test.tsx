import { fireEvent, render, screen } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import type { Scenario } from "../api/types";
import { makeRun } from "../test/fixtures";
import { collectParams, SchedulePanel } from "./SchedulePanel";

const scenario: Scenario = {
  key: "left-turn",
  name: "Unprotected left turn",
  description: "VUT turns left across an oncoming target",
  methods: ["baseline", "troublemaker"],
  parameters: [
    { name: "target_speed_mps", label: "Target speed", unit: "m/s", min: 1, max: 5, default: 3 },
    { name: "vut_speed_mps", label: "VUT speed", unit: "m/s", min: 2, max: 10, default: null },
  ],
  participants: [{ id: "vut", role: "vut" }],
  risk: { m_s: 6, n_s: 6 },
};

describe("collectParams", () => {
  it("leaves empty inputs out and parses the rest", () => {
    expect(collectParams(scenario.parameters, { target_speed_mps: " 4.5 " })).toEqual({
      params: { target_speed_mps: 4.5 },
    });
  });

  it("rejects values outside the range, inclusive bounds allowed", () => {
    expect(collectParams(scenario.parameters, { target_speed_mps: "5" })).toEqual({
      params: { target_speed_mps: 5 },
    });
    expect(collectParams(scenario.parameters, { target_speed_mps: "5.1" })).toEqual({
      error: "Target speed: 5.1 m/s is outside 1–5 m/s",
    });
    expect(collectParams(scenario.parameters, { vut_speed_mps: "abc" })).toEqual({
      error: 'VUT speed: "abc" is not a number',
    });
  });
});

describe("SchedulePanel", () => {
  it("keeps what the operator typed when the scenario list is re-read", () => {
    const props = { selectedKey: "left-turn", onSelect: vi.fn(), onSchedule: vi.fn() };
    const { rerender } = render(<SchedulePanel scenarios={[scenario]} {...props} />);
    fireEvent.change(screen.getByLabelText("Method"), { target: { value: "troublemaker" } });
    fireEvent.change(screen.getByTestId("param-vut_speed_mps"), { target: { value: "8" } });
    rerender(<SchedulePanel scenarios={[structuredClone(scenario)]} {...props} />);
    expect((screen.getByLabelText("Method") as HTMLSelectElement).value).toBe("troublemaker");
    expect((screen.getByTestId("param-vut_speed_mps") as HTMLInputElement).value).toBe("8");
  });

  it("schedules the chosen method with the filled-in parameters", async () => {
    const onSchedule = vi.fn().mockResolvedValue(makeRun({ id: 21 }));
    render(
      <SchedulePanel
        scenarios={[scenario]}
        selectedKey="left-turn"
        onSelect={vi.fn()}
        onSchedule={onSchedule}
      />,
    );
    fireEvent.change(screen.getByLabelText("Method"), { target: { value: "troublemaker" } });
    fireEvent.change(screen.getByTestId("param-vut_speed_mps"), { target: { value: "8" } });
    fireEvent.click(screen.getByTestId("schedule"));
    expect(await screen.findByText("Scheduled run #21")).toBeTruthy();
    expect(onSchedule).toHaveBeenCalledWith({
      scenario_key: "left-turn",
      method: "troublemaker",
      params: { vut_speed_mps: 8 },
    });
  });

  it("does not send an out-of-range value", async () => {
    const onSchedule = vi.fn();
    render(
      <SchedulePanel
        scenarios={[scenario]}
        selectedKey="left-turn"
        onSelect={vi.fn()}
        onSchedule={onSchedule}
      />,
    );
    fireEvent.change(screen.getByTestId("param-target_speed_mps"), { target: { value: "0.5" } });
    fireEvent.click(screen.getByTestId("schedule"));
    expect((await screen.findByRole("alert")).textContent).toContain("outside 1–5 m/s");
    expect(onSchedule).not.toHaveBeenCalled();
  });

  it("lists the parameter ranges", () => {
    render(
      <SchedulePanel
        scenarios={[scenario]}
        selectedKey="left-turn"
        onSelect={vi.fn()}
        onSchedule={vi.fn()}
      />,
    );
    expect(screen.getByText("1–5 m/s")).toBeTruthy();
    expect(screen.getByText(scenario.description)).toBeTruthy();
  });
});

describe("SchedulePanel, several runs", () => {
  it("queues the same concrete scenario n times", async () => {
    let id = 30;
    const onSchedule = vi.fn(async () => makeRun({ id: id++ }));
    render(
      <SchedulePanel
        scenarios={[scenario]}
        selectedKey="left-turn"
        onSelect={vi.fn()}
        onSchedule={onSchedule}
      />,
    );
    fireEvent.change(screen.getByTestId("run-count"), { target: { value: "3" } });
    fireEvent.click(screen.getByTestId("schedule"));
    expect(await screen.findByText("Scheduled runs #30, #31, #32")).toBeTruthy();
    expect(onSchedule).toHaveBeenCalledTimes(3);
  });

  it("says which runs were scheduled before one was refused", async () => {
    const onSchedule = vi
      .fn()
      .mockResolvedValueOnce(makeRun({ id: 5 }))
      .mockRejectedValueOnce(new Error("queue is full"));
    render(
      <SchedulePanel
        scenarios={[scenario]}
        selectedKey="left-turn"
        onSelect={vi.fn()}
        onSchedule={onSchedule}
      />,
    );
    fireEvent.change(screen.getByTestId("run-count"), { target: { value: "2" } });
    fireEvent.click(screen.getByTestId("schedule"));
    expect((await screen.findByRole("alert")).textContent).toBe(
      "queue is full (scheduled before that: #5)",
    );
  });

  it("is not offered to a viewer", () => {
    render(
      <SchedulePanel
        scenarios={[scenario]}
        selectedKey="left-turn"
        onSelect={vi.fn()}
        onSchedule={vi.fn()}
        userRole="viewer"
      />,
    );
    const button = screen.getByTestId("schedule") as HTMLButtonElement;
    expect(button.disabled).toBe(true);
    expect(button.title).toBe("needs the operator role (you are viewer)");
  });
});
