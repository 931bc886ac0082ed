/**
 * How fresh a piece of live data is. The thresholds are the operator's contract: what is
 * drawn as live really is live.
 */

/** Participant data older than this is shown amber. */
export const LATE_AFTER_S = 0.5;
/** Participant data older than this is shown red and labelled "stale". */
export const STALE_AFTER_S = 2;
/** A vehicle on the map not updated for longer than this is drawn greyed and hatched. */
export const VEHICLE_STALE_AFTER_S = 1;
/**
 * With the socket open, no message for longer than this marks the link stale. The backend
 * sends field status at 2 Hz, so a healthy link never goes quiet for 1.5 s.
 */
export const LINK_QUIET_AFTER_S = 1.5;

export type Freshness = "fresh" | "late" | "stale" | "none";

/** Classifies an age in seconds; `null` (never heard from) is "none". */
export function classifyAge(ageS: number | null): Freshness {
  if (ageS === null || Number.isNaN(ageS)) return "none";
  if (ageS > STALE_AFTER_S) return "stale";
  if (ageS > LATE_AFTER_S) return "late";
  return "fresh";
}

export type SocketState = "connecting" | "open" | "closed";
export type LinkStatus = "live" | "reconnecting" | "stale";

/**
 * Link indicator state. All times are local unix seconds.
 * - socket not open: "reconnecting" (the connection retries by itself);
 * - open, data within {@link LINK_QUIET_AFTER_S}: "live";
 * - open, just connected and nothing received yet: still "reconnecting";
 * - open but quiet for longer: "stale".
 */
export function linkStatus(
  socket: SocketState,
  openedAt: number | null,
  lastMessageAt: number | null,
  now: number,
): LinkStatus {
  if (socket !== "open") return "reconnecting";
  if (lastMessageAt !== null && openedAt !== null && lastMessageAt >= openedAt) {
    return now - lastMessageAt > LINK_QUIET_AFTER_S ? "stale" : "live";
  }
  if (openedAt !== null && now - openedAt <= LINK_QUIET_AFTER_S) return "reconnecting";
  return "stale";
}
