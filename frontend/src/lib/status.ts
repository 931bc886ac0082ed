/** The outcome of an operator's action, as one line for them to read. */
export interface Status {
  ok: boolean;
  text: string;
}

/**
 * The class and ARIA role of a status line: success is announced politely ("status"), a
 * failure at once ("alert").
 */
export function statusProps(ok: boolean): { className: "ok" | "error"; role: "status" | "alert" } {
  return ok ? { className: "ok", role: "status" } : { className: "error", role: "alert" };
}
