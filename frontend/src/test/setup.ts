import { afterEach } from "vitest";

// Pure-logic tests run in the node environment (faster); only DOM tests need cleanup.
if (typeof document !== "undefined") {
  const { cleanup } = await import("@testing-library/react");
  afterEach(() => {
    cleanup();
    sessionStorage.clear();
  });
}
