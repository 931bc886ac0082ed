import { useCallback, useEffect, useRef, useState } from "react";
import { errorText } from "../api/client";

/** Re-renders the caller every `intervalMs`; returns the tick count. */
export function useTicker(intervalMs: number): number {
  const [tick, setTick] = useState(0);
  useEffect(() => {
    const id = setInterval(() => setTick((n) => n + 1), intervalMs);
    return () => clearInterval(id);
  }, [intervalMs]);
  return tick;
}

export interface Polled<T> {
  data: T | null;
  error: string | null;
  /** Fetch now (coalesced with a request already in flight). */
  refresh: () => void;
}

/**
 * Fetches with `fetcher` at mount and then every `intervalMs` (never two requests at
 * once); with `intervalMs` null, at mount and on `refresh` only (for data that an event says
 * has changed). `fetcher` must be stable (wrap it in useCallback); changing it fetches at once
 * and restarts polling, and an answer still in flight from the previous fetcher is dropped.
 */
export function usePolling<T>(fetcher: () => Promise<T>, intervalMs: number | null): Polled<T> {
  const [data, setData] = useState<T | null>(null);
  const [error, setError] = useState<string | null>(null);
  const inFlight = useRef(false);
  const again = useRef(false);
  const alive = useRef(true);
  // The loop below always calls the newest fetcher: a change of filters while a request is
  // in flight is fetched right after it, not at the next poll.
  const fetcherRef = useRef(fetcher);
  fetcherRef.current = fetcher;

  const run = useCallback(async () => {
    if (inFlight.current) {
      again.current = true;
      return;
    }
    inFlight.current = true;
    try {
      do {
        again.current = false;
        const used = fetcherRef.current;
        try {
          const value = await used();
          if (!alive.current) return;
          // An answer to an older question (the filters changed meanwhile) is not shown.
          if (used !== fetcherRef.current) again.current = true;
          else {
            setData(value);
            setError(null);
          }
        } catch (e) {
          if (!alive.current) return;
          if (used !== fetcherRef.current) again.current = true;
          else setError(errorText(e));
        }
      } while (again.current && alive.current);
    } finally {
      inFlight.current = false;
    }
  }, []);

  // biome-ignore lint/correctness/useExhaustiveDependencies: a new fetcher (new filters) fetches at once
  useEffect(() => {
    alive.current = true;
    void run();
    const id = intervalMs === null ? undefined : setInterval(() => void run(), intervalMs);
    return () => {
      alive.current = false;
      clearInterval(id);
    };
  }, [run, intervalMs, fetcher]);

  const refresh = useCallback(() => void run(), [run]);
  return { data, error, refresh };
}

/**
 * The offset of a paged, filtered list. `filter` wraps a filter's setter so that changing the
 * filter goes back to the first page.
 */
export function usePageOffset() {
  const [offset, setOffset] = useState(0);
  const filter = (set: (v: string) => void) => (v: string) => {
    set(v);
    setOffset(0);
  };
  return { offset, setOffset, filter };
}
