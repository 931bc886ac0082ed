import { type FormEvent, useEffect, useState } from "react";
import { errorText } from "../api/client";
import type { CreateRunRequest, Run, Scenario, ScenarioParameter } from "../api/types";

interface Props {
  scenarios: Scenario[] | null;
  selectedKey: string | null;
  onSelect: (key: string) => void;
  onSchedule: (req: CreateRunRequest) => Promise<Run>;
}

/**
 * Parses the parameter inputs. Empty inputs are left out (the backend chooses); anything
 * else must be a number within [min, max]. Returns the params or the first problem.
 */
export function collectParams(
  parameters: ScenarioParameter[],
  values: Record<string, string>,
): { params: Record<string, number> } | { error: string } {
  const params: Record<string, number> = {};
  for (const p of parameters) {
    const raw = (values[p.name] ?? "").trim();
    if (raw === "") continue;
    const v = Number(raw);
    if (!Number.isFinite(v)) return { error: `${p.label}: "${raw}" is not a number` };
    if (v < p.min || v > p.max) {
      return { error: `${p.label}: ${v} ${p.unit} is outside ${p.min}–${p.max} ${p.unit}` };
    }
    params[p.name] = v;
  }
  return { params };
}

export function SchedulePanel({ scenarios, selectedKey, onSelect, onSchedule }: Props) {
  const scenario = scenarios?.find((s) => s.key === selectedKey) ?? null;
  const [method, setMethod] = useState("");
  const [values, setValues] = useState<Record<string, string>>({});
  const [message, setMessage] = useState<{ ok: boolean; text: string } | null>(null);
  const [busy, setBusy] = useState(false);

  useEffect(() => {
    setMethod(scenario?.methods[0] ?? "");
    setValues({});
  }, [scenario]);

  async function submit(e: FormEvent) {
    e.preventDefault();
    if (!scenario) return;
    const collected = collectParams(scenario.parameters, values);
    if ("error" in collected) {
      setMessage({ ok: false, text: collected.error });
      return;
    }
    setBusy(true);
    try {
      const run = await onSchedule({
        scenario_key: scenario.key,
        method,
        params: collected.params,
      });
      setMessage({ ok: true, text: `Scheduled run #${run.id}` });
    } catch (err) {
      setMessage({ ok: false, text: errorText(err) });
    } finally {
      setBusy(false);
    }
  }

  return (
    <section className="panel" aria-label="Scenarios">
      <h2>Scenarios</h2>
      {!scenarios ? (
        <p className="muted">Loading scenarios…</p>
      ) : scenarios.length === 0 ? (
        <p className="muted">The backend offers no scenarios.</p>
      ) : (
        <form onSubmit={submit} noValidate className="schedule-form">
          <label>
            Scenario
            <select
              name="scenario"
              value={selectedKey ?? ""}
              onChange={(e) => onSelect(e.target.value)}
            >
              {scenarios.map((s) => (
                <option key={s.key} value={s.key}>
                  {s.name}
                </option>
              ))}
            </select>
          </label>
          {scenario && (
            <>
              <p className="description">{scenario.description}</p>
              <label>
                Method
                <select name="method" value={method} onChange={(e) => setMethod(e.target.value)}>
                  {scenario.methods.map((m) => (
                    <option key={m} value={m}>
                      {m}
                    </option>
                  ))}
                </select>
              </label>
              {scenario.parameters.length > 0 && (
                <table className="dense params">
                  <thead>
                    <tr>
                      <th>parameter</th>
                      <th>range</th>
                      <th>value</th>
                    </tr>
                  </thead>
                  <tbody>
                    {scenario.parameters.map((p) => (
                      <tr key={p.name}>
                        <td>
                          <label htmlFor={`param-${p.name}`}>{p.label}</label>
                        </td>
                        <td className="num">
                          {p.min}–{p.max} {p.unit}
                        </td>
                        <td>
                          <input
                            id={`param-${p.name}`}
                            name={p.name}
                            data-testid={`param-${p.name}`}
                            type="number"
                            inputMode="decimal"
                            step="any"
                            min={p.min}
                            max={p.max}
                            placeholder={p.default === null ? "auto" : String(p.default)}
                            value={values[p.name] ?? ""}
                            onChange={(e) => setValues({ ...values, [p.name]: e.target.value })}
                          />
                        </td>
                      </tr>
                    ))}
                  </tbody>
                </table>
              )}
              <button type="submit" data-testid="schedule" disabled={busy || !method}>
                Schedule
              </button>
            </>
          )}
          {message && (
            <p className={message.ok ? "ok" : "error"} role={message.ok ? "status" : "alert"}>
              {message.text}
            </p>
          )}
        </form>
      )}
    </section>
  );
}
