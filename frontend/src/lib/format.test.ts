// @vitest-environment node
import { describe, expect, it } from "vitest";
import vectors from "../../../tests/vectors/format_fixed.json";
import { makeRun } from "../test/fixtures";
import { formatPet, formatSeconds, formatTimestamp, formatValue } from "./format";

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
