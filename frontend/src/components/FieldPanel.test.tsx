import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import type { Participant } from "../api/types";
import { makeField } from "../test/fixtures";
import { FieldPanel } from "./FieldPanel";

const participant = (id: string, age_s: number | null): Participant => ({
  id,
  role: "target",
  online: true,
  age_s,
  rate_hz: 20,
  ready: true,
  mode: "auto",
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
