import { USER_ROLES, type UserRole } from "../api/types";

/** Whether a user with `role` may do what needs `needed` (roles are ordered, backend/auth). */
export function hasRole(role: string | null | undefined, needed: UserRole): boolean {
  const have = USER_ROLES.indexOf(role as UserRole);
  return have >= 0 && have >= USER_ROLES.indexOf(needed);
}

/** Tooltip for a control the user's role does not allow, or undefined when allowed. */
export function roleHint(role: string | null | undefined, needed: UserRole): string | undefined {
  return hasRole(role, needed)
    ? undefined
    : `needs the ${needed} role (you are ${role || "unknown"})`;
}
