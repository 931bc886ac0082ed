import { render, screen } from "@testing-library/react";
import { describe, expect, it } from "vitest";
import { PetHistogram } from "./PetHistogram";

describe("PetHistogram", () => {
  it("counts as severe what the API's m and n make severe", () => {
    const measured = [-2.0, -1.5];
    const label = (m_s: number, n_s: number) => {
      const { unmount } = render(
        <PetHistogram requested={[]} measured={measured} risk={{ m_s, n_s }} />,
      );
      const text = screen.getByRole("img").getAttribute("aria-label");
      unmount();
      return text;
    };
    // m = n = 6: severe for |ψ| < 2.32 s; m = 4, n = 8: for ψ in (-0.97, 4.97) s.
    expect(label(6, 6)).toContain("2 of them severe");
    expect(label(4, 8)).toContain("0 of them severe");
  });
});
