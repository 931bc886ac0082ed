import { afterEach, beforeEach, describe, expect, it, vi } from "vitest";
import {
  backoffDelayMs,
  LiveConnection,
  liveUrl,
  parseLiveMessage,
  parseLiveMessages,
} from "./live";

class FakeSocket {
  static instances: FakeSocket[] = [];
  url: string;
  onopen: ((ev: Event) => void) | null = null;
  onmessage: ((ev: MessageEvent) => void) | null = null;
  onclose: ((ev: CloseEvent) => void) | null = null;
  onerror: ((ev: Event) => void) | null = null;
  closed = false;

  constructor(url: string) {
    this.url = url;
    FakeSocket.instances.push(this);
  }
  close() {
    this.closed = true;
  }
  open() {
    this.onopen?.(new Event("open"));
  }
  message(data: unknown) {
    this.onmessage?.(new MessageEvent("message", { data: JSON.stringify(data) }));
  }
  drop(code = 1006) {
    this.onclose?.(new CloseEvent("close", { code }));
  }
}

function connect(overrides: Partial<ConstructorParameters<typeof LiveConnection>[0]> = {}) {
  const onMessage = vi.fn();
  const onSocketState = vi.fn();
  const onAuthFailure = vi.fn();
  const conn = new LiveConnection({
    url: "ws://h/api/live?token=t",
    onMessage,
    onSocketState,
    onAuthFailure,
    WebSocketImpl: FakeSocket as unknown as typeof WebSocket,
    random: () => 1, // the full delay, so the timing is exact
    initialBackoffMs: 100,
    maxBackoffMs: 1000,
    ...overrides,
  });
  return { conn, onMessage, onSocketState, onAuthFailure };
}

const last = () => FakeSocket.instances[FakeSocket.instances.length - 1] as FakeSocket;

describe("liveUrl", () => {
  it("follows the page's scheme and host and carries the token", () => {
    expect(liveUrl({ protocol: "http:", host: "localhost:5173" }, "a b")).toBe(
      "ws://localhost:5173/api/live?token=a%20b&frames=batch",
    );
    expect(liveUrl({ protocol: "https:", host: "tm.example" }, "x")).toBe(
      "wss://tm.example/api/live?token=x&frames=batch",
    );
  });
});

describe("backoffDelayMs", () => {
  it("doubles up to the cap, jittered between half and all", () => {
    expect(backoffDelayMs(0, 500, 10_000, () => 1)).toBe(500);
    expect(backoffDelayMs(3, 500, 10_000, () => 1)).toBe(4000);
    expect(backoffDelayMs(10, 500, 10_000, () => 1)).toBe(10_000);
    expect(backoffDelayMs(3, 500, 10_000, () => 0)).toBe(2000);
  });
});

describe("parseLiveMessages", () => {
  it("unpacks a batch in order and keeps only its known frames", () => {
    const batch = JSON.stringify({
      type: "batch",
      frames: [{ type: "state", participant: "t1" }, { type: "other" }, 3, { type: "queue" }],
    });
    expect(parseLiveMessages(batch)).toEqual([
      { type: "state", participant: "t1" },
      { type: "queue" },
    ]);
    expect(parseLiveMessages('{"type":"batch","frames":"x"}')).toEqual([]);
    expect(parseLiveMessages('{"type":"run","run":{}}')).toEqual([{ type: "run", run: {} }]);
    expect(parseLiveMessages("not json")).toEqual([]);
  });
});

describe("parseLiveMessage", () => {
  it("accepts known types and ignores the rest", () => {
    expect(parseLiveMessage('{"type":"run","run":{}}')).toEqual({ type: "run", run: {} });
    expect(parseLiveMessage('{"type":"other"}')).toBeNull();
    expect(parseLiveMessage("not json")).toBeNull();
    expect(parseLiveMessage(new ArrayBuffer(2))).toBeNull();
  });
});

describe("LiveConnection", () => {
  beforeEach(() => {
    vi.useFakeTimers();
    FakeSocket.instances = [];
  });
  afterEach(() => {
    vi.useRealTimers();
  });

  it("delivers parsed messages and reports the socket state", () => {
    const { conn, onMessage, onSocketState } = connect();
    conn.start();
    expect(last().url).toBe("ws://h/api/live?token=t");
    last().open();
    last().message({ type: "planner", run_id: 1 });
    expect(onMessage).toHaveBeenCalledWith({ type: "planner", run_id: 1 });
    expect(onSocketState.mock.calls.map((c) => c[0])).toEqual(["connecting", "open"]);
    conn.stop();
  });

  it("reconnects with growing delays while connections fail", () => {
    const { conn } = connect();
    conn.start();
    last().drop();
    expect(FakeSocket.instances).toHaveLength(1);
    vi.advanceTimersByTime(99);
    expect(FakeSocket.instances).toHaveLength(1);
    vi.advanceTimersByTime(1);
    expect(FakeSocket.instances).toHaveLength(2);
    // Opens but drops before any data: still backing off (200 ms now).
    last().open();
    last().drop();
    vi.advanceTimersByTime(199);
    expect(FakeSocket.instances).toHaveLength(2);
    vi.advanceTimersByTime(1);
    expect(FakeSocket.instances).toHaveLength(3);
    conn.stop();
  });

  it("resets the backoff once a connection delivers data", () => {
    const { conn } = connect();
    conn.start();
    last().drop();
    vi.advanceTimersByTime(100);
    last().drop();
    vi.advanceTimersByTime(200);
    last().open();
    last().message({ type: "field" });
    last().drop();
    vi.advanceTimersByTime(100);
    expect(FakeSocket.instances).toHaveLength(4);
    conn.stop();
  });

  it("stops retrying and reports an auth failure on a policy close", () => {
    const { conn, onAuthFailure } = connect();
    conn.start();
    last().drop(4401);
    vi.advanceTimersByTime(10_000);
    expect(onAuthFailure).toHaveBeenCalledTimes(1);
    expect(FakeSocket.instances).toHaveLength(1);
    conn.stop();
  });

  it("does not reconnect after stop", () => {
    const { conn } = connect();
    conn.start();
    const ws = last();
    conn.stop();
    expect(ws.closed).toBe(true);
    ws.drop();
    vi.advanceTimersByTime(10_000);
    expect(FakeSocket.instances).toHaveLength(1);
  });
});
