// @vitest-environment node
import { describe, expect, it } from "vitest";
import vectors from "../../../tests/vectors/format_fixed.json";
import { makeRun } from "../test/fixtures";
import {
  formatClock,
  formatPet,
  formatSeconds,
  formatTimestamp,
  formatValidity,
  formatValue,
} from "./format";

const result = (min_pet_s: number | null) => ({
  min_pet_s,
  signed_pet_s: null,
  first: null,
  min_predicted_pet_s: null,
});

describe("formatPet", () => {
  it("formats with two decimals and the unit", () => {
    expect(formatPet(result(2.414))).toBe("PET 2.41 s");
    expect(formatPet(result(2.416))).toBe("PET 2.42 s");
    expect(formatPet(result(0))).toBe("PET 0.00 s");
  });

  it("shows a dash when there is no PET or no result", () => {
    expect(formatPet(result(null))).toBe("PET —");
    expect(formatPet(makeRun().result)).toBe("PET —");
    expect(formatPet(result(Number.NaN))).toBe("PET —");
  });
});

describe("formatSeconds", () => {
  it("formats or dashes", () => {
    expect(formatSeconds(1.234)).toBe("1.23 s");
    expect(formatSeconds(null)).toBe("—");
    expect(formatSeconds(undefined)).toBe("—");
  });
});

describe("formatTimestamp", () => {
  it("formats local date and time", () => {
    const d = new Date(2024, 2, 5, 7, 8, 9);
    expect(formatTimestamp(d.getTime() / 1000)).toBe("2024-03-05 07:08:09");
    expect(formatTimestamp(null)).toBe("—");
  });
});

describe("formatValue and the campaign report round alike", () => {
  // The same vectors hold engine/report.py::fixed to this rule (tests/engine/test_report.py).
  it.each(vectors.cases as Array<[number, number, string]>)(
    "%f to %i decimals is %s",
    (v, d, text) => {
      expect(formatValue(v, d)).toBe(text);
    },
  );
});

describe("one time format: local, 24 h", () => {
  it("writes an afternoon time on the 24 h clock, with milliseconds where asked", () => {
    const d = new Date(2026, 11, 19, 18, 45, 30, 438); // local 18:45:30.438
    const unix = d.getTime() / 1000;
    expect(formatClock(unix)).toBe("18:45:30");
    expect(formatClock(unix, true)).toBe("18:45:30.438");
    expect(formatTimestamp(unix)).toBe("2026-12-19 18:45:30");
    expect(formatTimestamp(unix, true)).toBe("2026-12-19 18:45:30.438");
    expect(formatClock(null)).toBe("—");
  });
});

describe("formatValidity", () => {
  it("is one wording for every page", () => {
    expect(formatValidity(true)).toBe("valid");
    expect(formatValidity(false, ["a", null, "b"])).toBe("invalid: a; b");
    expect(formatValidity(false)).toBe("invalid: no reason given");
    expect(formatValidity(null)).toBe("—");
  });
});
