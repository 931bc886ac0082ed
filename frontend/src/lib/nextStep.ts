import type { FieldStatus, Run } from "../api/types";
import { hasRole } from "./roles";

/** What the operator should do now, in one sentence, and how urgent it reads. */
export interface NextStep {
  text: string;
  /** "do": the operator's move; "wait": the field is busy; "alarm": something must be cleared. */
  tone: "do" | "wait" | "alarm";
}

/**
 * The next step on the field for someone of `role`, from the field's state, its active run and
 * the queue: a newcomer's first screen says "schedule a run", an armed run "press Start". Who
 * may do it is said when it is not `role` (starting needs an instructor, scheduling an operator).
 */
export function nextStep(
  field: FieldStatus | null,
  active: Run | null,
  queue: readonly Run[] | null,
  role: string,
): NextStep | null {
  if (field === null) return null;
  const instructor = hasRole(role, "instructor");
  const operator = hasRole(role, "operator");
  const who = (can: boolean, verb: string, need: string) =>
    can ? `${verb[0]?.toUpperCase()}${verb.slice(1)}` : `An ${need} must ${verb}`;
  if (field.estop_latched) {
    return {
      tone: "alarm",
      text: `Emergency stop latched. ${who(instructor, "press Reset e-stop", "instructor")} once the field is safe.`,
    };
  }
  if (field.hold_reason) {
    return {
      tone: "alarm",
      text: `On hold (${field.hold_reason}). ${who(instructor, "press Confirm re-arm", "instructor")} when every participant is ready.`,
    };
  }
  if (active?.state === "running" || field.state === "running") {
    return {
      tone: "wait",
      text: `Run #${active?.id ?? field.active_run_id} is running: watch it; Stop ends it, EMERGENCY STOP halts the field.`,
    };
  }
  if (active?.state === "armed" || field.state === "armed") {
    return {
      tone: "do",
      text: `Run #${active?.id ?? field.active_run_id} is armed. ${who(instructor, "press Start", "instructor")}.`,
    };
  }
  const go = field.gonogo;
  if (go?.required && go.run_id != null && !go.confirmed) {
    return go.go
      ? {
          tone: "do",
          text: `Run #${go.run_id} waits for its go/no-go: ${
            instructor ? "check it and press Confirm go" : "an instructor must check it and confirm"
          }.`,
        }
      : {
          tone: "wait",
          text: `Run #${go.run_id}: no-go (${go.reason ?? "a check is red"}). It arms once every check is green and an instructor confirms.`,
        };
  }
  const waiting = (queue ?? []).filter((r) => r.state === "queued");
  if (waiting.length > 0) {
    return {
      tone: "wait",
      text: `Run #${waiting[0]?.id} is next: the field brings everyone to their start poses and arms it; Start follows.`,
    };
  }
  if (field.state === "resetting") {
    return { tone: "wait", text: "The field is resetting everyone to their start poses." };
  }
  return {
    tone: "do",
    text: `Nothing is scheduled. ${
      operator ? "Schedule a run" : "An operator must schedule a run"
    } (Schedule, on the left) or a campaign.`,
  };
}
