/**
 * The app's views, addressed by the URL hash (`#/history`, `#/runs/12`) so that a reload, a
 * bookmark or a link in a chat keeps the view, and the backend needs no route of its own.
 */
import { useEffect, useState } from "react";

export type Route =
  | { view: "live" }
  | { view: "history" }
  | { view: "run"; runId: number }
  | { view: "audit" }
  | { view: "users" }
  | { view: "campaigns" }
  | { view: "campaign"; campaignId: number };

export function parseRoute(hash: string): Route {
  const path = hash.replace(/^#/, "").replace(/\/+$/, "");
  const run = /^\/runs\/(\d+)$/.exec(path);
  if (run) return { view: "run", runId: Number(run[1]) };
  const campaign = /^\/campaigns\/(\d+)$/.exec(path);
  if (campaign) return { view: "campaign", campaignId: Number(campaign[1]) };
  switch (path) {
    case "/history":
      return { view: "history" };
    case "/audit":
      return { view: "audit" };
    case "/users":
      return { view: "users" };
    case "/campaigns":
      return { view: "campaigns" };
    default:
      return { view: "live" };
  }
}

export function hrefOf(route: Route): string {
  switch (route.view) {
    case "live":
      return "#/";
    case "run":
      return `#/runs/${route.runId}`;
    case "campaign":
      return `#/campaigns/${route.campaignId}`;
    default:
      return `#/${route.view}`;
  }
}

/** The current route, following hash changes. */
export function useRoute(): Route {
  const [route, setRoute] = useState(() => parseRoute(window.location.hash));
  useEffect(() => {
    const onChange = () => setRoute(parseRoute(window.location.hash));
    window.addEventListener("hashchange", onChange);
    return () => window.removeEventListener("hashchange", onChange);
  }, []);
  return route;
}
