import { describe, expect, it } from "vitest";
import { statusProps } from "./status";

describe("statusProps", () => {
  it("announces success politely and a failure at once", () => {
    expect(statusProps(true)).toEqual({ className: "ok", role: "status" });
    expect(statusProps(false)).toEqual({ className: "error", role: "alert" });
  });
});
