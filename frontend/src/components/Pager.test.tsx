import { fireEvent, render, screen } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { Pager } from "./Pager";

const newer = () => screen.getByRole("button", { name: "← newer" }) as HTMLButtonElement;
const older = () => screen.getByRole("button", { name: "older →" }) as HTMLButtonElement;

describe("Pager", () => {
  it("offers neither direction on a first, short page", () => {
    render(<Pager offset={0} pageSize={50} count={3} onOffset={() => {}} />);
    expect(newer().disabled).toBe(true);
    expect(older().disabled).toBe(true);
  });

  it("moves a page either way, never before the first item", () => {
    const onOffset = vi.fn();
    render(
      <Pager offset={30} pageSize={50} count={50} onOffset={onOffset} olderTestId="older">
        <span>between</span>
      </Pager>,
    );
    expect(screen.getByText("between")).toBeTruthy();
    fireEvent.click(screen.getByTestId("older"));
    expect(onOffset).toHaveBeenLastCalledWith(80);
    fireEvent.click(newer());
    expect(onOffset).toHaveBeenLastCalledWith(0);
  });
});
