import { type FormEvent, useEffect, useState } from "react";
import { errorText } from "../api/client";
import type { CreateRunRequest, Run, Scenario, ScenarioParameter } from "../api/types";
import { roleHint } from "../lib/roles";
import { scenarioChoices } from "../lib/scenarios";
import { type Status, statusProps } from "../lib/status";
import { SelectField } from "./SelectField";

interface Props {
  scenarios: Scenario[] | null;
  selectedKey: string | null;
  onSelect: (key: string) => void;
  onSchedule: (req: CreateRunRequest) => Promise<Run>;
  userRole?: string;
}

/** More identical runs than this at once is a campaign's job, not a form's. */
export const MAX_RUNS_AT_ONCE = 20;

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

/**
 * Scheduling, in ISO 34501's words: a logical scenario gives each parameter a range; the run
 * is a concrete scenario, one value per parameter (empty: the backend's default). The same
 * concrete scenario can be queued several times; drawing ψ* for many runs is a campaign's job
 * (the Campaigns view).
 */
export function SchedulePanel({
  scenarios,
  selectedKey,
  onSelect,
  onSchedule,
  userRole = "admin",
}: Props) {
  const scenario = scenarios?.find((s) => s.key === selectedKey) ?? null;
  const [method, setMethod] = useState("");
  const [values, setValues] = useState<Record<string, string>>({});
  const [count, setCount] = useState("1");
  const hint = roleHint(userRole, "operator");
  const [message, setMessage] = useState<Status | null>(null);
  const [busy, setBusy] = useState(false);

  // By key: the scenario list is re-read every minute, and an equal copy of the scenario must
  // not wipe what the operator has typed.
  const key = scenario?.key ?? null;
  const firstMethod = scenario?.methods[0] ?? "";
  // biome-ignore lint/correctness/useExhaustiveDependencies: reset only when the scenario changes
  useEffect(() => {
    setMethod(firstMethod);
    setValues({});
  }, [key]);

  async function submit(e: FormEvent) {
    e.preventDefault();
    if (!scenario) return;
    const collected = collectParams(scenario.parameters, values);
    if ("error" in collected) {
      setMessage({ ok: false, text: collected.error });
      return;
    }
    const n = Number(count);
    if (!Number.isInteger(n) || n < 1 || n > MAX_RUNS_AT_ONCE) {
      setMessage({ ok: false, text: `Runs: a whole number from 1 to ${MAX_RUNS_AT_ONCE}` });
      return;
    }
    setBusy(true);
    const ids: number[] = [];
    try {
      for (let i = 0; i < n; i++) {
        const run = await onSchedule({
          scenario_key: scenario.key,
          method,
          params: collected.params,
        });
        ids.push(run.id);
      }
      setMessage({
        ok: true,
        text: ids.length === 1 ? `Scheduled run #${ids[0]}` : `Scheduled runs #${ids.join(", #")}`,
      });
    } catch (err) {
      const done = ids.length > 0 ? ` (scheduled before that: #${ids.join(", #")})` : "";
      setMessage({ ok: false, text: `${errorText(err)}${done}` });
    } finally {
      setBusy(false);
    }
  }

  return (
    <section className="panel" aria-label="Scenarios">
      <h2>Schedule</h2>
      {!scenarios ? (
        <p className="muted">Loading scenarios…</p>
      ) : scenarios.length === 0 ? (
        <p className="muted">The backend offers no scenarios.</p>
      ) : (
        <form onSubmit={submit} noValidate className="schedule-form">
          <SelectField
            label="Logical scenario"
            name="scenario"
            value={selectedKey ?? ""}
            options={scenarioChoices(scenarios)}
            onChange={onSelect}
          />
          {scenario && (
            <>
              <p className="description">{scenario.description}</p>
              <SelectField
                label="Method"
                name="method"
                value={method}
                options={scenario.methods}
                onChange={setMethod}
              />
              {scenario.parameters.length > 0 && (
                <table className="dense params">
                  <thead>
                    <tr>
                      <th>parameter</th>
                      <th title="the logical scenario's range">range</th>
                      <th title="this run's value: the concrete scenario">concrete value</th>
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
              <label>
                Runs
                <input
                  name="count"
                  data-testid="run-count"
                  type="number"
                  min={1}
                  max={MAX_RUNS_AT_ONCE}
                  step={1}
                  value={count}
                  onChange={(e) => setCount(e.target.value)}
                />
              </label>
              <button
                type="submit"
                data-testid="schedule"
                title={hint}
                disabled={busy || !method || hint !== undefined}
              >
                Schedule
              </button>
              <p className="muted" data-testid="campaigns-note">
                Many runs with a sampled or fixed ψ*, measured together:{" "}
                <a href="#/campaigns">schedule a campaign</a>.
              </p>
            </>
          )}
          {message && <p {...statusProps(message.ok)}>{message.text}</p>}
        </form>
      )}
    </section>
  );
}
