import { useState } from "react";
import { errorText } from "../api/client";
import type { Estop, FieldState, FieldStatus, FixQuality, Participant } from "../api/types";
import { DASH, formatClock } from "../lib/format";
import { hasRole, roleHint } from "../lib/roles";
import { classifyAge } from "../lib/staleness";
import type { Received } from "../live/store";
import { GoNoGoPanel } from "./GoNoGo";

interface Props {
  field: Received<FieldStatus> | null;
  /** Local unix seconds. */
  now: number;
  userRole?: string;
  /** The instructor's confirmation of the go/no-go shown; absent: the panel has no button. */
  onConfirmGo?: (runId: number, generation: number) => Promise<unknown>;
  /** A controlled stop of one participant (operator); absent: no stop buttons. */
  onStopParticipant?: (participant: string) => Promise<unknown>;
}

/**
 * The backend reports field status at 2 Hz, so a report up to this old is simply the
 * latest one; only beyond it does the report's own age count against the participants.
 * Without this grace every healthy participant would flicker amber between reports.
 */
export const FIELD_REPORT_PERIOD_S = 0.5;

/** Sender-to-backend latency above these is shown amber / red (s). */
const LATENCY_LATE_S = 0.1;
const LATENCY_BAD_S = 0.3;

const FIX_CLASS: Record<FixQuality, string> = {
  rtk_fixed: "ok",
  rtk_float: "late",
  dgps: "late",
  gps: "bad",
  dead_reckoning: "bad",
  none: "bad",
};

/** A device's battery below these is shown amber / red (%). */
const BATTERY_LOW_PCT = 30;
const BATTERY_BAD_PCT = 15;
/** A GNSS solution or a device link older than these is shown amber / red (s). */
const DEVICE_AGE_LATE_S = 0.5;
const DEVICE_AGE_BAD_S = 2.0;

function deviceAgeClass(age: number | null | undefined): string {
  if (age === null || age === undefined) return "muted";
  return age > DEVICE_AGE_BAD_S ? "bad" : age > DEVICE_AGE_LATE_S ? "late" : "ok";
}

/** What the device says of itself (protocol v1 status); a dash where it reports nothing. */
function DeviceCells({ p }: { p: Participant }) {
  const battery = p.battery_pct ?? null;
  const age = (v: number | null | undefined) =>
    v === null || v === undefined ? DASH : `${v.toFixed(1)} s`;
  return (
    <>
      <td
        className={`num ${battery === null ? "muted" : battery < BATTERY_BAD_PCT ? "bad" : battery < BATTERY_LOW_PCT ? "late" : "ok"}`}
        data-testid={`battery-${p.id}`}
        title="the device's battery, as it reports it"
      >
        {battery === null ? DASH : `${battery.toFixed(0)}%`}
      </td>
      <td
        className={`num ${deviceAgeClass(p.gnss_age_s)}`}
        data-testid={`gnss-age-${p.id}`}
        title="age of the device's newest GNSS solution, as it last reported"
      >
        {age(p.gnss_age_s)}
      </td>
      <td
        className={`num ${deviceAgeClass(p.link_age_s)}`}
        data-testid={`link-age-${p.id}`}
        title="since the device last received anything on its link (a chassis: from the cloud; a gateway: from its receiver)"
      >
        {age(p.link_age_s)}
      </td>
    </>
  );
}

function latencyClass(latency: number | null): string {
  if (latency === null) return "muted";
  const a = Math.abs(latency);
  return a > LATENCY_BAD_S ? "bad" : a > LATENCY_LATE_S ? "late" : "ok";
}

/** Readiness (at the start pose, stationary, waiting for start) is what arming checks. */
const ARMING: ReadonlySet<FieldState> = new Set(["idle", "resetting", "armed"]);

const RUN_MODE_CLASS: Record<string, string> = {
  running: "ok",
  stopping: "late",
  stopped: "late",
  estopped: "bad",
};

/**
 * While the field arms, whether the participant is ready; otherwise (in a run, after an
 * e-stop) what it is doing, since no participant is "ready" once it has started.
 */
function StatusCell({ p, fieldState }: { p: Participant; fieldState: FieldState }) {
  const mode = p.mode ?? DASH;
  if (!ARMING.has(fieldState)) {
    return (
      <td className={RUN_MODE_CLASS[p.mode ?? ""] ?? "muted"} data-testid={`status-${p.id}`}>
        {mode}
      </td>
    );
  }
  return (
    <td className={p.ready ? "ok" : "late"} data-testid={`status-${p.id}`}>
      {p.ready ? "ready" : `not ready (${mode})`}
    </td>
  );
}

/** How far the cloud's clock is ahead of the participant's, with how sure the estimate is. */
function ClockCell({ p }: { p: Participant }) {
  const offset = p.clock_offset_s ?? null;
  const spread = p.clock_offset_uncertainty_s ?? null;
  return (
    <td
      className="num"
      data-testid={`clock-${p.id}`}
      title="add to the participant's timestamps to get the cloud's clock (includes the link's fastest latency)"
    >
      {offset === null
        ? DASH
        : `${offset >= 0 ? "+" : ""}${(offset * 1000).toFixed(0)}${
            spread === null ? "" : `±${(spread * 1000).toFixed(0)}`
          } ms`}
    </td>
  );
}

function StopCell({
  p,
  userRole,
  onStop,
}: {
  p: Participant;
  userRole?: string;
  onStop: (participant: string) => Promise<unknown>;
}) {
  const [error, setError] = useState<string | null>(null);
  const stop = async () => {
    setError(null);
    try {
      await onStop(p.id);
    } catch (e) {
      setError(errorText(e));
    }
  };
  return (
    <td>
      <button
        type="button"
        data-testid={`stop-${p.id}`}
        disabled={!hasRole(userRole, "operator")}
        title={
          roleHint(userRole, "operator") ??
          `controlled stop of ${p.id} only; a run it takes part in is aborted`
        }
        onClick={stop}
      >
        stop
      </button>
      {error && (
        <span className="error" role="alert">
          {" "}
          {error}
        </span>
      )}
    </td>
  );
}

function ParticipantRow({
  p,
  since,
  fieldState,
  userRole,
  onStop,
}: {
  p: Participant;
  since: number;
  fieldState: FieldState;
  userRole?: string;
  onStop?: (participant: string) => Promise<unknown>;
}) {
  const age = p.age_s === null ? null : p.age_s + since;
  const fresh = classifyAge(age);
  return (
    <tr data-testid={`participant-${p.id}`}>
      <td>{p.id}</td>
      <td>{p.role ?? DASH}</td>
      <td className={p.online ? "ok" : "bad"}>{p.online ? "online" : "offline"}</td>
      <td className={`age age-${fresh}`} data-testid={`age-${p.id}`} data-fresh={fresh}>
        {age === null ? DASH : `${age.toFixed(1)} s`}
        {fresh === "stale" ? " stale" : ""}
      </td>
      <td
        className={`num ${p.lost > 0 ? "late" : ""}`}
        data-testid={`rate-${p.id}`}
        title="state messages per second; lost: missing by sequence number"
      >
        {p.rate_hz.toFixed(1)} Hz{p.lost > 0 ? `, ${p.lost} lost` : ""}
      </td>
      <td
        className={`num ${latencyClass(p.latency_s)}`}
        data-testid={`latency-${p.id}`}
        title="sender timestamp to backend receipt, last message (includes clock offset)"
      >
        {p.latency_s === null ? DASH : `${(p.latency_s * 1000).toFixed(0)} ms`}
      </td>
      <td className={p.fix ? FIX_CLASS[p.fix] : "muted"} data-testid={`fix-${p.id}`}>
        {p.fix ?? DASH}
      </td>
      <td
        className={p.watchdog === "tripped" ? "bad" : p.watchdog === "ok" ? "ok" : "muted"}
        data-testid={`watchdog-${p.id}`}
      >
        {p.watchdog ?? DASH}
      </td>
      <ClockCell p={p} />
      <DeviceCells p={p} />
      <StatusCell p={p} fieldState={fieldState} />
      {onStop && <StopCell p={p} userRole={userRole} onStop={onStop} />}
    </tr>
  );
}

/** The command centre's own processes (bridge, …) and the database, as the API sees them. */
function Services({ status }: { status: FieldStatus }) {
  return (
    <p className="services" data-testid="services">
      <span className={status.database_ok ? "ok" : "bad"} data-testid="service-database">
        database {status.database_ok ? "ok" : "UNREACHABLE"}
      </span>
      {status.services.map((s) => {
        const ok = s.online && s.healthy;
        return (
          <span
            key={s.id}
            className={ok ? "ok" : "bad"}
            data-testid={`service-${s.id}`}
            title={s.detail ?? undefined}
          >
            {s.id} {!s.online ? "offline" : s.healthy ? "ok" : "unhealthy"}
            {!ok && s.detail ? `: ${s.detail}` : ""}
          </span>
        );
      })}
    </p>
  );
}

/** Per participant: when the latest e-stop was sent, how often, and when it was acknowledged. */
export function EstopAcks({ estop }: { estop: Estop }) {
  return (
    <div data-testid="estop-acks">
      <p className={estop.alarm ? "error" : "muted"} role={estop.alarm ? "alert" : undefined}>
        E-stop by {estop.actor} ({estop.role}) at {formatClock(estop.at)}
        {estop.alarm
          ? `: ${estop.alarm}`
          : estop.confirmed
            ? ": confirmed by every participant"
            : ""}
      </p>
      <table className="dense">
        <thead>
          <tr>
            <th>id</th>
            <th>sent</th>
            <th>acknowledged</th>
          </tr>
        </thead>
        <tbody>
          {estop.participants.map((p) => (
            <tr key={p.id} data-testid={`estop-ack-${p.id}`}>
              <td>{p.id}</td>
              <td>{p.sends === 1 ? "once" : `${p.sends} times`}</td>
              <td className={p.refused ? "bad" : p.acked_at === null ? "bad" : "ok"}>
                {p.refused
                  ? `refused: ${p.refused}`
                  : p.acked_at === null
                    ? "not yet"
                    : `after ${Math.round((p.acked_at - p.sent_at) * 1000)} ms`}
              </td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

/**
 * Every participant's link health, as last reported. Once reports stop arriving, the ages keep
 * growing locally, so a silent field turns amber, then red, instead of looking frozen-fresh.
 */
export function FieldPanel({ field, now, userRole, onConfirmGo, onStopParticipant }: Props) {
  const since = field ? Math.max(0, now - field.receivedAt - FIELD_REPORT_PERIOD_S) : 0;
  const status = field?.value;
  return (
    <section className="panel" aria-label="Field">
      <h2>Field {status?.field_id ? <span className="muted">{status.field_id}</span> : null}</h2>
      {status && <Services status={status} />}
      {status?.estop_latched && (
        <p className="error" data-testid="estop-latched">
          Emergency stop latched: nothing arms until an instructor resets the field.
        </p>
      )}
      {status?.estop?.active && <EstopAcks estop={status.estop} />}
      {status?.hold_reason && !status.estop_latched && (
        <p className="late" data-testid="field-hold">
          On hold: {status.hold_reason}
        </p>
      )}
      {status?.reason && !status.estop_latched && status.state !== "hold" && (
        <p className="late" data-testid="field-panel-reason">
          Field {status.state}: {status.reason}
        </p>
      )}
      {!status ? (
        <p className="muted">No field status yet.</p>
      ) : status.participants.length === 0 ? (
        <p className="muted">No participants.</p>
      ) : (
        <table className="dense">
          <thead>
            <tr>
              <th>id</th>
              <th>role</th>
              <th>online</th>
              <th>last msg</th>
              <th>rate</th>
              <th>latency</th>
              <th>fix</th>
              <th>watchdog</th>
              <th>clock</th>
              <th title="battery">batt</th>
              <th title="age of the newest GNSS solution">gnss</th>
              <th title="since the device last heard its link">link</th>
              <th>{ARMING.has(status.state) ? "ready" : "mode"}</th>
              {onStopParticipant && <th aria-label="stop" />}
            </tr>
          </thead>
          <tbody>
            {status.participants.map((p) => (
              <ParticipantRow
                key={p.id}
                p={p}
                since={since}
                fieldState={status.state}
                userRole={userRole}
                onStop={onStopParticipant}
              />
            ))}
          </tbody>
        </table>
      )}
      {status?.gonogo && (
        <GoNoGoPanel gonogo={status.gonogo} userRole={userRole} onConfirm={onConfirmGo} />
      )}
    </section>
  );
}
