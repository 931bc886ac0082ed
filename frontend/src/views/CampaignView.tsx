import { useCallback, useState } from "react";
import { type ApiClient, type Download, errorText, saveDownload } from "../api/client";
import type {
  CampaignDetail,
  CampaignDraw,
  CampaignRun,
  CampaignSummary,
  PetEstimate,
  SimulationProgress,
} from "../api/types";
import { describeSampling, ProgressBar } from "../components/CampaignList";
import { PetHistogram } from "../components/PetHistogram";
import { DASH, formatTimestamp, formatValue } from "../lib/format";
import { usePolling } from "../lib/hooks";
import { hasRole, roleHint } from "../lib/roles";
import { type Status, statusProps } from "../lib/status";

interface Props {
  api: ApiClient;
  campaignId: number;
  userRole: string;
  /** Hands a file to the browser; replaceable in tests. */
  save?: (d: Download) => void;
  /** Opens an empty tab (in the click, so pop-up blockers allow it); replaceable in tests. */
  openTab?: () => Window | null;
}

/** While runs are still to come the page follows them; afterwards it rarely changes. */
const POLL_MS = 3000;
/** The report is handed to its tab as a blob URL, revoked once the tab has surely read it. */
const REVOKE_AFTER_MS = 60_000;

function estimate(e: PetEstimate | null | undefined): string {
  if (!e) return `${DASH} (needs at least two valid weighted runs)`;
  return (
    `${e.value.toFixed(3)} ± ${e.std_error.toFixed(3)} ` +
    `(${Math.round(e.confidence * 100)} % CI ${e.ci_low.toFixed(3)}–${e.ci_high.toFixed(3)}, ` +
    `${e.interval}; n = ${e.n}, ESS = ${e.effective_n.toFixed(1)})`
  );
}

function rate(r: number | null, ci: number[] | null): string {
  if (r === null) return DASH;
  const interval =
    ci && ci.length === 2 ? ` (95 % CI ${ci[0]?.toFixed(2)}–${ci[1]?.toFixed(2)})` : "";
  return `${(r * 100).toFixed(1)} %${interval}`;
}

/** Table II's rows for the campaign (docs/metrics.md, "Per campaign"). */
export function summaryRows(s: CampaignSummary): Array<[string, string, string]> {
  const invalid = Object.entries(s.invalid_by_reason)
    .map(([k, n]) => `${k}: ${n}`)
    .join(", ");
  const pm = s.mean_min_pet_error_se_s === null ? "" : ` ± ${s.mean_min_pet_error_se_s.toFixed(2)}`;
  return [
    ["runs measured (valid / all)", `${s.valid_runs} / ${s.runs}`, "runs"],
    ["invalid runs by reason", invalid || "none", "invalid"],
    [
      "mean error of minimum PET |ψ − ψ*|",
      s.mean_min_pet_error_s === null ? DASH : `${s.mean_min_pet_error_s.toFixed(2)}${pm} s`,
      "pet-error",
    ],
    [
      "VUT max |jerk|, mean over runs (largest)",
      `${formatValue(s.vut_max_jerk_mps3, 2, "m/s³")} (${formatValue(s.vut_max_jerk_max_mps3, 2, "m/s³")})`,
      "jerk",
    ],
    [
      "targets' velocity Hausdorff distance (mean pairwise)",
      formatValue(s.velocity_hausdorff, 3, "m/s"),
      "hausdorff",
    ],
    [
      "severe-conflict rate (r > 0.85), valid runs",
      rate(s.severe_conflict_rate, s.severe_conflict_ci),
      "severe",
    ],
    ["collisions (all runs)", String(s.collisions), "collisions"],
    ["P(severe) under p (importance sampling)", estimate(s.p_severe_under_p), "p-severe"],
  ];
}

function yesNo(v: boolean | null): string {
  return v === null ? DASH : v ? "yes" : "no";
}

function RunRow({ run }: { run: CampaignRun }) {
  const validity = run.measured
    ? run.valid
      ? "valid"
      : run.invalid_reasons.join("; ")
    : run.state === "completed"
      ? "no telemetry: not measured"
      : DASH;
  return (
    <tr data-testid={`campaign-run-${run.id}`}>
      <td className="num">{run.index}</td>
      <td className="num">
        <a href={`#/runs/${run.id}`}>#{run.id}</a>
      </td>
      <td>
        <span className={`badge run-${run.state}`}>{run.state}</span>
      </td>
      <td className="num">{run.queue_position ?? DASH}</td>
      <td className="num" title={run.clipped ? "start distance clipped to its range" : undefined}>
        {formatValue(run.psi_target_s)}
        {run.clipped ? " ✂" : ""}
      </td>
      <td className="num">{formatValue(run.psi_command_s)}</td>
      <td className="num">{formatValue(run.start_offset_m, 1)}</td>
      <td className="num">{formatValue(run.weight, 3)}</td>
      <td className="num">{formatValue(run.signed_pet_s)}</td>
      <td className="num">{formatValue(run.pet_error_s)}</td>
      <td className="num">{formatValue(run.risk)}</td>
      <td>{yesNo(run.severe)}</td>
      <td className="num">{formatValue(run.vut_max_jerk_mps3)}</td>
      <td>{yesNo(run.collision)}</td>
      <td className={run.measured && !run.valid ? "error" : undefined}>{validity}</td>
      <td className={run.abort_reason ? "error" : undefined}>{run.abort_reason ?? DASH}</td>
      <td
        className={run.verdict === "fail" ? "error" : undefined}
        data-testid={`campaign-verdict-${run.id}`}
      >
        {run.verdict
          ? `${run.verdict}${run.verdict_comment ? `: ${run.verdict_comment}` : ""}`
          : run.verdict_comment || DASH}
      </td>
    </tr>
  );
}

function DrawRow({ draw }: { draw: CampaignDraw }) {
  return (
    <tr data-testid={`campaign-draw-${draw.index}`}>
      <td className="num">{draw.index}</td>
      <td className="num">{draw.round}</td>
      <td>
        <span className={`badge draw-${draw.status}`}>{draw.status}</span>
      </td>
      <td className="num">{formatValue(draw.psi_target_s)}</td>
      <td className="num">{formatValue(draw.psi_command_s)}</td>
      <td className="num">{formatValue(draw.weight, 3)}</td>
      <td className="num">{formatValue(draw.signed_pet_s)}</td>
      <td className="num">{formatValue(draw.pet_error_s)}</td>
      <td className="num">{formatValue(draw.risk)}</td>
      <td>{yesNo(draw.severe)}</td>
      <td>{draw.valid === null ? DASH : draw.valid ? "valid" : "invalid"}</td>
      <td className="num" title="attempts (repeat invalid) / jobs that started it">
        {draw.attempts} / {draw.tries}
      </td>
    </tr>
  );
}

/** What a simulated campaign's progress line says. */
export function simulationText(s: SimulationProgress): string {
  const parts = [
    `${s.done} / ${s.total} runs done`,
    `round ${Math.min(s.round, s.rounds)} of ${s.rounds} (${s.round_size} draws a round)`,
    `${s.running} running`,
    `${s.queued} waiting`,
  ];
  if (s.cancelled) parts.push(`${s.cancelled} cancelled`);
  if (s.retried) parts.push(`${s.retried} run again after their worker died`);
  return `${parts.join(", ")}; simulated VUT ${s.vut}`;
}

/** A simulated campaign's live progress and the operator's pause, resume and cancel. */
function SimulationPanel({
  api,
  campaign,
  simulation,
  userRole,
  refresh,
}: {
  api: ApiClient;
  campaign: CampaignDetail;
  simulation: SimulationProgress;
  userRole: string;
  refresh: () => void;
}) {
  const [status, setStatus] = useState<Status | null>(null);
  const [busy, setBusy] = useState(false);
  const operator = hasRole(userRole, "operator");
  const hint = roleHint(userRole, "operator");
  const live = simulation.status === "running" || simulation.status === "paused";

  async function act(what: "pause" | "resume" | "cancel") {
    setBusy(true);
    setStatus(null);
    try {
      if (what === "pause") await api.pauseCampaign(campaign.id);
      else if (what === "resume") await api.resumeCampaign(campaign.id);
      else await api.cancelCampaign(campaign.id);
      const done = { pause: "Paused", resume: "Resumed", cancel: "Cancelled" }[what];
      setStatus({ ok: true, text: `${done}: runs in flight finish and count` });
    } catch (e) {
      setStatus({ ok: false, text: `${what}: ${errorText(e)}` });
    } finally {
      setBusy(false);
      refresh();
    }
  }

  return (
    <>
      <p data-testid="campaign-simulation">
        Simulation (lockstep) on the job queue:{" "}
        <span className={`badge simulation-${simulation.status}`} data-testid="simulation-status">
          {simulation.status}
        </span>{" "}
        {simulationText(simulation)}
      </p>
      <div className="buttons">
        <button
          type="button"
          data-testid="campaign-pause"
          title={hint ?? "no draw begins until resumed; runs in flight finish"}
          disabled={busy || !operator || simulation.status !== "running"}
          onClick={() => void act("pause")}
        >
          Pause
        </button>
        <button
          type="button"
          data-testid="campaign-resume"
          title={hint ?? "run the campaign on"}
          disabled={busy || !operator || simulation.status !== "paused"}
          onClick={() => void act("resume")}
        >
          Resume
        </button>
        <button
          type="button"
          data-testid="campaign-cancel"
          title={hint ?? "cancel every draw not begun; runs in flight finish"}
          disabled={busy || !operator || !live}
          onClick={() => void act("cancel")}
        >
          Cancel
        </button>
      </div>
      {status && (
        <p {...statusProps(status.ok)} data-testid="campaign-simulation-status">
          {status.text}
        </p>
      )}
    </>
  );
}

function Report({
  api,
  campaign,
  save,
  openTab,
}: {
  api: ApiClient;
  campaign: CampaignDetail;
  save: (d: Download) => void;
  openTab: () => Window | null;
}) {
  const [status, setStatus] = useState<Status | null>(null);
  const [busy, setBusy] = useState(false);
  const ready = campaign.summary !== null;
  const executed = campaign.progress.completed + campaign.progress.aborted > 0;

  async function getOpenScenario() {
    setBusy(true);
    setStatus({ ok: true, text: "OpenSCENARIO: preparing…" });
    try {
      const file = await api.campaignOpenScenario(campaign.id);
      save(file);
      setStatus({ ok: true, text: `OpenSCENARIO: saved ${file.filename}` });
    } catch (e) {
      setStatus({ ok: false, text: `OpenSCENARIO: ${errorText(e)}` });
    } finally {
      setBusy(false);
    }
  }

  async function get(tab: Window | null) {
    setBusy(true);
    setStatus({ ok: true, text: "Report: preparing…" });
    try {
      const file = await api.campaignReport(campaign.id);
      if (tab) {
        const url = URL.createObjectURL(file.blob);
        tab.location.href = url;
        setTimeout(() => URL.revokeObjectURL(url), REVOKE_AFTER_MS);
        setStatus({ ok: true, text: `Report: opened ${file.filename}` });
      } else {
        save(file);
        setStatus({ ok: true, text: `Report: saved ${file.filename}` });
      }
    } catch (e) {
      tab?.close();
      setStatus({ ok: false, text: `Report: ${errorText(e)}` });
    } finally {
      setBusy(false);
    }
  }

  return (
    <div className="downloads">
      <button
        type="button"
        data-testid="campaign-report-open"
        disabled={busy || !ready}
        title={ready ? "the HTML report, in a new tab" : "no run has completed yet"}
        onClick={() => {
          const tab = openTab();
          if (tab === null) {
            setStatus({ ok: false, text: "Report: the browser blocked the new tab; download it" });
            return;
          }
          void get(tab);
        }}
      >
        Open report
      </button>
      <button
        type="button"
        data-testid="campaign-report-download"
        disabled={busy || !ready}
        title={ready ? "the self-contained HTML file" : "no run has completed yet"}
        onClick={() => void get(null)}
      >
        Download report
      </button>
      <button
        type="button"
        data-testid="campaign-xosc-download"
        disabled={busy || !executed}
        title={
          executed
            ? "every executed run as OpenSCENARIO 1.2 with its OpenDRIVE map and an index, zipped"
            : "no run has ended yet"
        }
        onClick={() => void getOpenScenario()}
      >
        Download OpenSCENARIO (zip)
      </button>
      {status && (
        <span className={status.ok ? "muted" : "error"} data-testid="campaign-report-status">
          {status.text}
        </span>
      )}
    </div>
  );
}

/** One campaign: what was asked, how far it is, Table II over its completed runs, each run. */
export function CampaignView({
  api,
  campaignId,
  userRole,
  save = saveDownload,
  openTab = () => window.open("", "_blank"),
}: Props) {
  const detail = usePolling(
    useCallback(() => api.campaign(campaignId), [api, campaignId]),
    POLL_MS,
  );
  const [cancelStatus, setCancelStatus] = useState<Status | null>(null);
  const campaign = detail.data?.id === campaignId ? detail.data : null;
  const hint = roleHint(userRole, "operator");

  async function cancel() {
    setCancelStatus(null);
    try {
      const out = await api.cancelCampaign(campaignId);
      const running = out.still_running_run_ids;
      setCancelStatus({
        ok: true,
        text:
          `Cancelled ${out.cancelled_run_ids.length} run(s)` +
          (running.length
            ? `; still running: #${running.join(", #")} (an instructor stops it)`
            : ""),
      });
    } catch (e) {
      setCancelStatus({ ok: false, text: `Cancel: ${errorText(e)}` });
    } finally {
      detail.refresh();
    }
  }

  return (
    <main className="page campaign-page" data-testid={`campaign-page-${campaignId}`}>
      <p>
        <a href="#/campaigns">← campaigns</a>
      </p>
      {detail.error && (
        <p className="error">
          Campaign #{campaignId}: {detail.error}
        </p>
      )}
      {!campaign ? (
        <p className="muted">Loading campaign #{campaignId}…</p>
      ) : (
        <>
          <section className="panel" aria-label="Campaign">
            <h2>
              Campaign #{campaign.id}{" "}
              <span className={`badge campaign-${campaign.status}`} data-testid="campaign-status">
                {campaign.status}
              </span>
            </h2>
            <p data-testid="campaign-spec">
              {campaign.spec.scenario_key}, {campaign.spec.method}, {campaign.spec.sampling}{" "}
              sampling ({describeSampling(campaign.spec)}), {campaign.spec.runs} runs, seed{" "}
              {campaign.spec.seed}
              {campaign.spec.calibrate ? ", calibrated run to run" : ""}
              {campaign.spec.start_spread_m > 0
                ? `, starts spread ±${campaign.spec.start_spread_m} m`
                : ""}
              ; created {formatTimestamp(campaign.created_at)} by {campaign.created_by ?? DASH}
            </p>
            {campaign.data_provenance !== "observed" && (
              <p className="late" data-testid="campaign-provenance">
                Naturalistic PET data ({campaign.data_source}): {campaign.data_provenance}, not
                observed on real roads.
              </p>
            )}
            <ProgressBar progress={campaign.progress} testId="campaign-progress" />
            {campaign.simulation && (
              <SimulationPanel
                api={api}
                campaign={campaign}
                simulation={campaign.simulation}
                userRole={userRole}
                refresh={detail.refresh}
              />
            )}
            {!campaign.simulation && (
              <div className="buttons">
                <button
                  type="button"
                  data-testid="campaign-cancel"
                  title={hint ?? "cancel every queued or armed run of this campaign"}
                  disabled={
                    !hasRole(userRole, "operator") ||
                    campaign.progress.queued + campaign.progress.armed === 0
                  }
                  onClick={() => void cancel()}
                >
                  Cancel queued runs
                </button>
              </div>
            )}
            {cancelStatus && (
              <p {...statusProps(cancelStatus.ok)} data-testid="campaign-cancel-status">
                {cancelStatus.text}
              </p>
            )}
            <Report api={api} campaign={campaign} save={save} openTab={openTab} />
          </section>
          <section className="panel" aria-label="Summary">
            <h2>Summary (Table II)</h2>
            <PetHistogram
              requested={[...campaign.runs, ...campaign.draws].flatMap((r) =>
                r.psi_target_s === null ? [] : [r.psi_target_s],
              )}
              measured={[
                ...campaign.runs.flatMap((r) =>
                  r.measured && r.valid && r.signed_pet_s !== null ? [r.signed_pet_s] : [],
                ),
                ...campaign.draws.flatMap((d) =>
                  d.valid && d.signed_pet_s !== null ? [d.signed_pet_s] : [],
                ),
              ]}
              risk={campaign.risk}
            />
            {campaign.summary === null ? (
              <p className="muted" data-testid="campaign-summary-none">
                No run has completed with telemetry yet: nothing to summarise.
              </p>
            ) : (
              <>
                <table className="dense kv" data-testid="campaign-summary">
                  <tbody>
                    {summaryRows(campaign.summary).map(([label, value, key]) => (
                      <tr key={key}>
                        <th scope="row">{label}</th>
                        <td data-testid={`summary-${key}`}>{value}</td>
                      </tr>
                    ))}
                  </tbody>
                </table>
                {campaign.summary.unmeasured_run_ids.length > 0 && (
                  <p className="late">
                    Completed but not measured (telemetry missing): #
                    {campaign.summary.unmeasured_run_ids.join(", #")}
                  </p>
                )}
                <p className="muted">
                  Over the completed runs' persisted telemetry; definitions in docs/metrics.md.
                </p>
              </>
            )}
          </section>
          {campaign.kind === "lockstep" && (
            <section className="panel" aria-label="Draws">
              <h2>Draws (simulated)</h2>
              <table className="dense" data-testid="campaign-draws">
                <thead>
                  <tr>
                    <th>#</th>
                    <th title="calibration round: commanded with what the rounds before it realised">
                      round
                    </th>
                    <th>state</th>
                    <th title="requested signed PET">ψ* (s)</th>
                    <th title="the ψ the planner was told">ψ cmd (s)</th>
                    <th title="p(ψ*)/q(ψ*)">weight</th>
                    <th title="measured signed PET (last attempt)">ψ (s)</th>
                    <th>|ψ − ψ*| (s)</th>
                    <th>r</th>
                    <th>severe</th>
                    <th>validity</th>
                    <th title="attempts / jobs that started it">tries</th>
                  </tr>
                </thead>
                <tbody>
                  {campaign.draws.map((d) => (
                    <DrawRow key={d.index} draw={d} />
                  ))}
                </tbody>
              </table>
            </section>
          )}
          <section className="panel" aria-label="Runs" hidden={campaign.kind === "lockstep"}>
            <h2>Runs</h2>
            <table className="dense">
              <thead>
                <tr>
                  <th>#</th>
                  <th>run</th>
                  <th>state</th>
                  <th>queue</th>
                  <th title="requested signed PET; ✂: start distance clipped">ψ* (s)</th>
                  <th title="the ψ the planner was told: ψ* corrected by the campaign's calibration">
                    ψ cmd (s)
                  </th>
                  <th title="offset of the target's start from the one ψ* asks for (> 0: farther out)">
                    start Δ (m)
                  </th>
                  <th title="p(ψ*)/q(ψ*)">weight</th>
                  <th title="measured signed PET">ψ (s)</th>
                  <th>|ψ − ψ*| (s)</th>
                  <th>r</th>
                  <th>severe</th>
                  <th>max |jerk| (m/s³)</th>
                  <th>collision</th>
                  <th>validity</th>
                  <th>abort reason</th>
                  <th title="an operator's verdict on the run (its page)">verdict</th>
                </tr>
              </thead>
              <tbody>
                {campaign.runs.map((run) => (
                  <RunRow key={run.id} run={run} />
                ))}
              </tbody>
            </table>
          </section>
        </>
      )}
    </main>
  );
}
