/** One choice of a select: its value and what the operator reads. */
export interface Choice {
  value: string;
  label: string;
}

interface Props {
  label: string;
  value: string;
  /** Plain strings are their own label. */
  options: ReadonlyArray<string | Choice>;
  onChange: (value: string) => void;
  /** The label of an extra empty choice that means "no filter" (value ""); none if absent. */
  any?: string;
  testId?: string;
  name?: string;
}

/** A labelled select: the filters of the history and campaign lists, the scheduling forms. */
export function SelectField({ label, value, options, onChange, any, testId, name }: Props) {
  return (
    <label>
      {label}
      <select
        data-testid={testId}
        name={name}
        value={value}
        onChange={(e) => onChange(e.target.value)}
      >
        {any !== undefined && <option value="">{any}</option>}
        {options.map((o) => {
          const choice = typeof o === "string" ? { value: o, label: o } : o;
          return (
            <option key={choice.value} value={choice.value}>
              {choice.label}
            </option>
          );
        })}
      </select>
    </label>
  );
}
