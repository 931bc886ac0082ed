import { useEffect, useState } from "react";
import { type ApiClient, errorText } from "../api/client";
import type { Run, Verdict } from "../api/types";
import { formatTimestamp } from "../lib/format";
import { type Status, statusProps } from "../lib/status";

interface Props {
  api: Pick<ApiClient, "setVerdict">;
  run: Run;
}

const JUDGED = new Set(["completed", "aborted"]);

/**
 * An operator's pass/fail verdict and comment on a run that has ended (audited; the campaign
 * report and campaign file carry it). The form starts from what is stored and keeps the
 * operator's draft while the page polls the run.
 */
export function RunVerdict({ api, run }: Props) {
  const [verdict, setVerdict] = useState<Verdict | null>(run.verdict ?? null);
  const [comment, setComment] = useState(run.verdict_comment ?? "");
  const [status, setStatus] = useState<Status | null>(null);
  const [busy, setBusy] = useState(false);
  // Another operator's verdict (a newer verdict_at) replaces the form's starting point.
  const storedAt = run.verdict_at ?? null;
  // biome-ignore lint/correctness/useExhaustiveDependencies: only a newer stored verdict resets the draft
  useEffect(() => {
    setVerdict(run.verdict ?? null);
    setComment(run.verdict_comment ?? "");
  }, [storedAt]);

  if (!JUDGED.has(run.state)) {
    return (
      <section className="panel" aria-label="Verdict" data-testid="run-verdict">
        <h2>Verdict</h2>
        <p className="muted">A verdict is given once the run has ended.</p>
      </section>
    );
  }
  const save = async () => {
    setBusy(true);
    setStatus(null);
    try {
      const saved = await api.setVerdict(run.id, verdict, comment.trim() || null);
      setStatus({
        ok: true,
        text: `saved: ${saved.verdict ?? "no verdict"} (${saved.verdict_by})`,
      });
    } catch (e) {
      setStatus({ ok: false, text: errorText(e) });
    } finally {
      setBusy(false);
    }
  };
  return (
    <section className="panel" aria-label="Verdict" data-testid="run-verdict">
      <h2>Verdict</h2>
      <p data-testid="run-verdict-stored" className={run.verdict === "fail" ? "bad" : undefined}>
        {run.verdict_at === null || run.verdict_at === undefined
          ? "Not judged yet."
          : `${run.verdict ?? "no verdict"}${run.verdict_comment ? `: ${run.verdict_comment}` : ""} — ${run.verdict_by}, ${formatTimestamp(run.verdict_at)}`}
      </p>
      <fieldset>
        <legend>pass / fail</legend>
        {(["pass", "fail"] as const).map((v) => (
          <label key={v}>
            <input
              type="radio"
              name={`verdict-${run.id}`}
              value={v}
              checked={verdict === v}
              onChange={() => setVerdict(v)}
              data-testid={`verdict-${v}`}
            />{" "}
            {v}
          </label>
        ))}
        <label>
          <input
            type="radio"
            name={`verdict-${run.id}`}
            value=""
            checked={verdict === null}
            onChange={() => setVerdict(null)}
            data-testid="verdict-none"
          />{" "}
          not judged
        </label>
      </fieldset>
      <label>
        comment
        <textarea
          data-testid="verdict-comment"
          maxLength={4000}
          rows={3}
          value={comment}
          onChange={(e) => setComment(e.target.value)}
        />
      </label>
      <button type="button" data-testid="verdict-save" disabled={busy} onClick={save}>
        Save verdict
      </button>
      {status && (
        <p {...statusProps(status.ok)} data-testid="verdict-status">
          {status.text}
        </p>
      )}
    </section>
  );
}
