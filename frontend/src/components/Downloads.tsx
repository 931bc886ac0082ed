import { useState } from "react";
import { type ApiClient, type Download, errorText, saveDownload } from "../api/client";
import { type Status, statusProps } from "../lib/status";

interface Props {
  api: ApiClient;
  runId: number;
  /** Whether the run has started (before that there is nothing to download). */
  started: boolean;
  /** Hands the file to the browser; replaceable in tests. */
  save?: (d: Download) => void;
}

function size(bytes: number): string {
  return bytes < 1024 ? `${bytes} B` : `${(bytes / 1024).toFixed(1)} kB`;
}

/**
 * The run's files. The API needs the bearer token, so each is fetched and handed to the
 * browser as a blob rather than linked.
 */
export function Downloads({ api, runId, started, save = saveDownload }: Props) {
  const [status, setStatus] = useState<Status | null>(null);
  const [busy, setBusy] = useState(false);

  async function get(label: string, fetchFile: () => Promise<Download>) {
    setBusy(true);
    setStatus({ ok: true, text: `${label}: downloading…` });
    try {
      const file = await fetchFile();
      save(file);
      setStatus({ ok: true, text: `${label}: saved ${file.filename} (${size(file.blob.size)})` });
    } catch (e) {
      setStatus({ ok: false, text: `${label}: ${errorText(e)}` });
    } finally {
      setBusy(false);
    }
  }

  return (
    <section className="panel" aria-label="Downloads">
      <h2>Downloads</h2>
      <div className="downloads">
        <button
          type="button"
          data-testid="download-csv"
          disabled={busy || !started}
          onClick={() => get("CSV", () => api.downloadTelemetry(runId, "csv"))}
        >
          Telemetry CSV
        </button>
        <button
          type="button"
          data-testid="download-parquet"
          disabled={busy || !started}
          onClick={() => get("Parquet", () => api.downloadTelemetry(runId, "parquet"))}
        >
          Telemetry Parquet
        </button>
        <button
          type="button"
          data-testid="download-rrd"
          disabled={busy || !started}
          title="A past run for Rerun: drop the file on the header's Rerun viewer"
          onClick={() => get("Rerun recording", () => api.downloadRecording(runId))}
        >
          Rerun recording
        </button>
        <button
          type="button"
          data-testid="download-mcap"
          disabled={busy || !started}
          title="Foxglove's schemas: opens in Foxglove or Lichtblick"
          onClick={() => get("MCAP", () => api.downloadMcap(runId))}
        >
          MCAP (Foxglove)
        </button>
        <button
          type="button"
          data-testid="download-xosc"
          disabled={busy || !started}
          title="the run as OpenSCENARIO 1.2 with its OpenDRIVE map, zipped (once it has ended)"
          onClick={() => get("OpenSCENARIO", () => api.downloadOpenScenario(runId))}
        >
          OpenSCENARIO
        </button>
      </div>
      {status && (
        <p {...statusProps(status.ok)} data-testid="download-status">
          {status.text}
        </p>
      )}
    </section>
  );
}
