import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import type { Participant } from "../api/types";
import { makeField } from "../test/fixtures";
import { FieldPanel } from "./FieldPanel";

const participant = (id: string, age_s: number | null): Participant => ({
  id,
  role: "target",
  online: true,
  age_s,
  rate_hz: 20,
  latency_s: 0.01,
  lost: 0,
  ready: true,
  mode: "running",
  watchdog: "ok",
  fix: "rtk_fixed",
});

describe("FieldPanel", () => {
  it("colours each participant's age by staleness", () => {
    const field = makeField({
      participants: [participant("a", 0.1), participant("b", 1), participant("c", 5)],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("age-a").dataset.fresh).toBe("fresh");
    expect(screen.getByTestId("age-b").dataset.fresh).toBe("late");
    expect(screen.getByTestId("age-c").dataset.fresh).toBe("stale");
    expect(screen.getByTestId("age-c").textContent).toBe("5.0 s stale");
    expect(screen.getByTestId("age-c").className).toContain("age-stale");
  });

  it("does not age a report within the reporting period", () => {
    const field = makeField({ participants: [participant("a", 0.1)] });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100.45} />);
    expect(screen.getByTestId("age-a").dataset.fresh).toBe("fresh");
    expect(screen.getByTestId("age-a").textContent).toBe("0.1 s");
  });

  it("ages the report once no new status arrives", () => {
    const field = makeField({ participants: [participant("a", 0.1)] });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={103} />);
    expect(screen.getByTestId("age-a").dataset.fresh).toBe("stale");
    expect(screen.getByTestId("age-a").textContent).toBe("2.6 s stale");
  });

  it("shows participants never heard from as unknown age", () => {
    const field = makeField({ participants: [{ ...participant("v", null), online: false }] });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("age-v").dataset.fresh).toBe("none");
    expect(screen.getByTestId("participant-v").textContent).toContain("offline");
  });
});

describe("FieldPanel link health", () => {
  it("shows latency, fix quality and watchdog, flagging the bad ones", () => {
    const field = makeField({
      participants: [
        { ...participant("a", 0.1), latency_s: 0.02, fix: "rtk_fixed", watchdog: "ok" },
        { ...participant("b", 0.1), latency_s: 0.45, fix: "gps", watchdog: "tripped", lost: 3 },
      ],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("latency-a").textContent).toBe("20 ms");
    expect(screen.getByTestId("latency-a").className).toContain("ok");
    expect(screen.getByTestId("latency-b").className).toContain("bad");
    expect(screen.getByTestId("fix-b").className).toContain("bad");
    expect(screen.getByTestId("watchdog-b").textContent).toBe("tripped");
    expect(screen.getByTestId("watchdog-b").className).toContain("bad");
    expect(screen.getByTestId("rate-b").textContent).toBe("20.0 Hz, 3 lost");
    expect(screen.getByTestId("rate-b").className).toContain("late");
    expect(screen.getByTestId("rate-a").textContent).toBe("20.0 Hz");
  });

  it("says why the field cannot arm", () => {
    const field = makeField({ state: "idle", reason: "cannot arm: t1: 3.2 m from its start pose" });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("field-panel-reason").textContent).toBe(
      "Field idle: cannot arm: t1: 3.2 m from its start pose",
    );
    expect(screen.queryByTestId("estop-latched")).toBeNull();
  });

  it("says once that an e-stop is latched", () => {
    const field = makeField({
      state: "estopped",
      reason: "emergency stop latched: an instructor must reset the field",
      estop_latched: true,
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("estop-latched")).toBeTruthy();
    expect(screen.queryByTestId("field-panel-reason")).toBeNull();
  });
});

describe("FieldPanel services", () => {
  it("shows the database and each service, with what is wrong", () => {
    const field = makeField({
      database_ok: false,
      services: [
        { id: "bridge", online: true, healthy: false, detail: "database writes failing", t: 1 },
        { id: "worker", online: true, healthy: true, detail: null, t: 1 },
      ],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("service-database").textContent).toBe("database UNREACHABLE");
    expect(screen.getByTestId("service-bridge").textContent).toBe(
      "bridge unhealthy: database writes failing",
    );
    expect(screen.getByTestId("service-bridge").className).toBe("bad");
    expect(screen.getByTestId("service-worker").className).toBe("ok");
  });
});

describe("FieldPanel readiness", () => {
  const moving = { ...participant("t1", 0.1), ready: false, mode: "running" };

  it("shows readiness while the field arms", () => {
    const field = makeField({
      state: "resetting",
      participants: [{ ...moving, mode: "resetting" }, participant("vut", 0.1)],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("status-t1").textContent).toBe("not ready (resetting)");
    expect(screen.getByTestId("status-vut").textContent).toBe("ready");
    expect(screen.getByRole("columnheader", { name: "ready" })).toBeTruthy();
  });

  it("shows what each participant does during a run, not that it is not ready", () => {
    const field = makeField({
      state: "running",
      participants: [moving, { ...moving, id: "t2", mode: "estopped" }],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("status-t1").textContent).toBe("running");
    expect(screen.getByTestId("status-t1").className).toBe("ok");
    expect(screen.getByTestId("status-t2").className).toBe("bad");
    expect(screen.queryByText(/not ready/)).toBeNull();
    expect(screen.getByRole("columnheader", { name: "mode" })).toBeTruthy();
  });

  it("shows each link's clock offset and its uncertainty", () => {
    const field = makeField({
      participants: [
        { ...participant("a", 0.1), clock_offset_s: -2.9871, clock_offset_uncertainty_s: 0.004 },
        participant("b", 0.1),
      ],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("clock-a").textContent).toBe("-2987±4 ms");
    expect(screen.getByTestId("clock-b").textContent).toBe("—");
  });
});

describe("FieldPanel's e-stop", () => {
  it("lists every participant's acknowledgement and says what holds the field", () => {
    const estop = {
      key: "k",
      at: 1000,
      actor: "o1",
      role: "operator",
      confirmed: false,
      confirmed_at: null,
      alarm: "e-stop not acknowledged: t1 silent for 400 ms (4 sent)",
      active: true,
      participants: [
        { id: "vut", sent_at: 1000, sends: 1, acked_at: 1000.006, refused: null },
        { id: "t1", sent_at: 1000, sends: 4, acked_at: null, refused: null },
      ],
    };
    const { rerender } = render(
      <FieldPanel
        field={{ value: makeField({ estop_latched: true, estop }), receivedAt: 0 }}
        now={0}
      />,
    );
    expect(screen.getByTestId("estop-ack-vut").textContent).toContain("after 6 ms");
    expect(screen.getByTestId("estop-ack-t1").textContent).toContain("4 times");
    expect(screen.getByTestId("estop-ack-t1").textContent).toContain("not yet");
    expect(screen.getByRole("alert").textContent).toContain("t1 silent");
    rerender(
      <FieldPanel
        field={{
          value: makeField({
            state: "hold",
            hold_reason: "after the emergency stop by o1: an instructor confirms the re-arm",
            estop: { ...estop, active: false },
          }),
          receivedAt: 0,
        }}
        now={0}
      />,
    );
    expect(screen.queryByTestId("estop-acks")).toBeNull();
    expect(screen.getByTestId("field-hold").textContent).toContain("confirms the re-arm");
  });
});

describe("FieldPanel device health and per-participant stop", () => {
  it("shows battery, GNSS and link age where the device reports them", () => {
    const field = makeField({
      participants: [
        { ...participant("t1", 0.1), battery_pct: 12.4, gnss_age_s: 0.05, link_age_s: 3.2 },
        participant("vut", 0.1),
      ],
    });
    render(<FieldPanel field={{ value: field, receivedAt: 100 }} now={100} />);
    expect(screen.getByTestId("battery-t1").textContent).toBe("12%");
    expect(screen.getByTestId("battery-t1").className).toContain("bad");
    expect(screen.getByTestId("gnss-age-t1").textContent).toBe("0.1 s");
    expect(screen.getByTestId("link-age-t1").className).toContain("bad");
    expect(screen.getByTestId("battery-vut").textContent).toBe("—");
    expect(screen.queryByTestId("stop-t1")).toBeNull(); // no handler: no buttons
  });

  it("stops one participant, for an operator only", async () => {
    const onStop = vi.fn().mockResolvedValue({ participant: "t1", aborted_run_id: null });
    const field = makeField({ participants: [participant("t1", 0.1)] });
    const { rerender } = render(
      <FieldPanel
        field={{ value: field, receivedAt: 100 }}
        now={100}
        userRole="viewer"
        onStopParticipant={onStop}
      />,
    );
    expect((screen.getByTestId("stop-t1") as HTMLButtonElement).disabled).toBe(true);
    rerender(
      <FieldPanel
        field={{ value: field, receivedAt: 100 }}
        now={100}
        userRole="operator"
        onStopParticipant={onStop}
      />,
    );
    fireEvent.click(screen.getByTestId("stop-t1"));
    await waitFor(() => expect(onStop).toHaveBeenCalledWith("t1"));
  });
});
