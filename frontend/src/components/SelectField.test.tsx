import { fireEvent, render, screen } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { SelectField } from "./SelectField";

const select = () => screen.getByLabelText("Method") as HTMLSelectElement;
const options = () => [...select().options].map((o) => [o.value, o.textContent]);

describe("SelectField", () => {
  it("offers the choices, with an empty 'any' first when asked", () => {
    render(
      <SelectField
        label="Method"
        value=""
        options={["baseline", { value: "troublemaker", label: "Troublemaker (game)" }]}
        onChange={() => {}}
        any="any"
      />,
    );
    expect(options()).toEqual([
      ["", "any"],
      ["baseline", "baseline"],
      ["troublemaker", "Troublemaker (game)"],
    ]);
    expect(select().value).toBe("");
  });

  it("has no empty choice unless asked, and reports the chosen value", () => {
    const onChange = vi.fn();
    render(
      <SelectField
        label="Method"
        value="baseline"
        options={["baseline", "troublemaker"]}
        onChange={onChange}
        testId="method"
      />,
    );
    expect(options().map(([v]) => v)).toEqual(["baseline", "troublemaker"]);
    fireEvent.change(screen.getByTestId("method"), { target: { value: "troublemaker" } });
    expect(onChange).toHaveBeenCalledWith("troublemaker");
  });
});
