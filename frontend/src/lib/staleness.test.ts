// @vitest-environment node
import { describe, expect, it } from "vitest";
import { classifyAge, linkStatus } from "./staleness";

describe("classifyAge", () => {
  it.each([
    [null, "none"],
    [0, "fresh"],
    [0.5, "fresh"],
    [0.51, "late"],
    [2, "late"],
    [2.01, "stale"],
    [120, "stale"],
  ] as const)("age %s s is %s", (age, expected) => {
    expect(classifyAge(age)).toBe(expected);
  });
});

describe("linkStatus", () => {
  it("is reconnecting while the socket is not open, whatever arrived before", () => {
    expect(linkStatus("closed", 100, 100, 100.1)).toBe("reconnecting");
    expect(linkStatus("connecting", null, null, 0)).toBe("reconnecting");
  });

  it("is live when open and data arrived recently", () => {
    expect(linkStatus("open", 100, 101, 102)).toBe("live");
  });

  it("is stale when open but quiet", () => {
    expect(linkStatus("open", 100, 101, 102.6)).toBe("stale");
  });

  it("does not count data from before the current connection", () => {
    // Opened at 105 after a drop; the last message (104) came over the old socket.
    expect(linkStatus("open", 105, 104, 105.2)).toBe("reconnecting");
    expect(linkStatus("open", 105, 104, 107)).toBe("stale");
  });
});
