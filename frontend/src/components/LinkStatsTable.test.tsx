import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import type { LinkSummary } from "../api/types";
import { LinkStatsTable } from "./LinkStatsTable";

function link(overrides: Partial<LinkSummary>): LinkSummary {
  return {
    participant: "vut",
    snapshots: 10,
    rate_hz: 20,
    latency_ms_p50: 4.25,
    latency_ms_p99: 12,
    states: 200,
    lost: 0,
    duplicates: 0,
    restarts: 0,
    commands: 3,
    unacked: 0,
    rtt_ms_p50: null,
    rtt_ms_max: null,
    ...overrides,
  };
}

describe("LinkStatsTable", () => {
  it("shows each participant's link, a missing figure as a dash", () => {
    render(<LinkStatsTable links={[link({}), link({ participant: "t1", rtt_ms_max: 31.5 })]} />);
    const vut = screen.getByTestId("link-vut").textContent;
    expect(vut).toContain("20.0 Hz");
    expect(vut).toContain("4.3 ms");
    expect(vut).toContain("—");
    expect(screen.getByTestId("link-t1").textContent).toContain("31.5 ms");
  });

  it("marks a link that lost states", () => {
    render(<LinkStatsTable links={[link({ lost: 4 }), link({ participant: "t1" })]} />);
    expect(screen.getByTestId("lost-vut").className).toBe("num late");
    expect(screen.getByTestId("lost-t1").className).toBe("num");
  });

  it("says when the run has none", () => {
    render(<LinkStatsTable links={[]} />);
    expect(screen.getByTestId("links-empty").textContent).toBe("no link statistics for this run");
  });
});
