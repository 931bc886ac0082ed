import { fireEvent, render, screen, waitFor } from "@testing-library/react";
import { describe, expect, it, vi } from "vitest";
import { type ApiClient, ApiError } from "../api/client";
import { Downloads } from "./Downloads";

const button = (id: string) => screen.getByTestId(id) as HTMLButtonElement;

describe("Downloads", () => {
  it("fetches the telemetry with the client and hands it to the browser", async () => {
    const file = { blob: new Blob(["a,b\n"]), filename: "run-3-telemetry.csv" };
    const api = { downloadTelemetry: vi.fn().mockResolvedValue(file) };
    const save = vi.fn();
    render(<Downloads api={api as unknown as ApiClient} runId={3} started save={save} />);
    fireEvent.click(button("download-csv"));
    await waitFor(() => expect(save).toHaveBeenCalledWith(file));
    expect(api.downloadTelemetry).toHaveBeenCalledWith(3, "csv");
    expect(screen.getByTestId("download-status").textContent).toBe(
      "CSV: saved run-3-telemetry.csv (4 B)",
    );
  });

  it("shows the backend's refusal", async () => {
    const api = {
      downloadTelemetry: vi.fn().mockRejectedValue(new ApiError(404, "run 3 not found")),
    };
    render(<Downloads api={api as unknown as ApiClient} runId={3} started save={vi.fn()} />);
    fireEvent.click(button("download-parquet"));
    expect((await screen.findByRole("alert")).textContent).toBe("Parquet: run 3 not found");
  });

  it("offers the Rerun recording", async () => {
    const file = { blob: new Blob(["rrd"]), filename: "run-3.rrd" };
    const api = { downloadRecording: vi.fn().mockResolvedValue(file) };
    const save = vi.fn();
    render(<Downloads api={api as unknown as ApiClient} runId={3} started save={save} />);
    fireEvent.click(button("download-rrd"));
    await waitFor(() => expect(save).toHaveBeenCalledWith(file));
    expect(api.downloadRecording).toHaveBeenCalledWith(3);
  });

  it("offers the run as OpenSCENARIO", async () => {
    const file = { blob: new Blob(["PK"]), filename: "run-3-openscenario.zip" };
    const api = { downloadOpenScenario: vi.fn().mockResolvedValue(file) };
    const save = vi.fn();
    render(<Downloads api={api as unknown as ApiClient} runId={3} started save={save} />);
    fireEvent.click(button("download-xosc"));
    await waitFor(() => expect(save).toHaveBeenCalledWith(file));
    expect(api.downloadOpenScenario).toHaveBeenCalledWith(3);
    expect(screen.getByTestId("download-status").textContent).toBe(
      "OpenSCENARIO: saved run-3-openscenario.zip (2 B)",
    );
  });

  it("offers the run as MCAP for Foxglove", async () => {
    const file = { blob: new Blob(["mcap"]), filename: "run-3.mcap" };
    const api = { downloadMcap: vi.fn().mockResolvedValue(file) };
    const save = vi.fn();
    render(<Downloads api={api as unknown as ApiClient} runId={3} started save={save} />);
    fireEvent.click(button("download-mcap"));
    await waitFor(() => expect(save).toHaveBeenCalledWith(file));
    expect(api.downloadMcap).toHaveBeenCalledWith(3);
  });

  it("has nothing to offer before the run started", () => {
    render(<Downloads api={{} as ApiClient} runId={3} started={false} save={vi.fn()} />);
    expect(button("download-csv").disabled).toBe(true);
    expect(button("download-xosc").disabled).toBe(true);
  });
});
