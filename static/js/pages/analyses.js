// Analyses list: failed (with the reason), then flagged and pending first, verdict badges, min α̂, critical edges, filters.
import { api } from "../api.js";
import { badge, empty, fmt, fmtTime, h, link, verdictBadge } from "../dom.js";
import { trajectoryNames } from "../names.js";

const PAGE = 50;

export async function render(root) {
  const q = new URLSearchParams(location.search);
  const state = {
    verdict: q.get("verdict") || "",
    review_state: q.get("review_state") || "",
    flagged: q.get("flagged") || "",
    offset: Number(q.get("offset") || 0),
  };
  const select = (name, label, options) => h("label", {}, label + " ",
    h("select", { name, onchange: (e) => { state[name] = e.target.value; state.offset = 0; load(); } },
      options.map(([v, t]) => h("option", { value: v, selected: state[name] === v }, t))));
  const body = h("div", { class: "table-wrap" }, h("p", { class: "loading" }, "Loading analyses…"));
  root.append(
    h("div", { class: "page-head" }, h("h1", {}, "Analyses"),
      h("a", { href: "/trajectories", "data-link": true, class: "button primary" }, "Upload a trajectory")),
    h("form", { class: "filters", role: "search", onsubmit: (e) => e.preventDefault() },
      select("verdict", "Verdict", [["", "any"], ["unstable", "unstable"], ["stable", "stable"]]),
      select("review_state", "Review", [["", "any"], ["pending", "waiting for review"], ["approved", "approved"],
        ["rejected", "rejected"], ["changes_requested", "changes requested"], ["none", "not flagged"]]),
      select("flagged", "Flagged", [["", "any"], ["true", "flagged only"], ["false", "not flagged"]])),
    body);

  let timer = null;
  async function load() {
    const p = new URLSearchParams({ limit: PAGE, offset: state.offset, order: "flagged_first" });
    for (const k of ["verdict", "review_state", "flagged"]) if (state[k]) p.set(k, state[k]);
    history.replaceState(null, "", "/analyses?" + new URLSearchParams(Object.entries(state).filter(([, v]) => v)).toString());
    const page = await api("/analyses?" + p);
    const names = await trajectoryNames(page.items.map((a) => a.trajectory_id));
    if (!page.items.length) {
      body.replaceChildren(empty(state.verdict || state.review_state || state.flagged
        ? "No analysis matches these filters." : "No analyses yet.",
        h("p", {}, link("/trajectories", "Upload a trajectory"), " to analyse it.")));
      return;
    }
    body.replaceChildren(h("table", { class: "list" },
      h("thead", {}, h("tr", {}, ["#", "Trajectory", "Verdict", "min α̂", "min margin (mm)", "Critical edges", "Review", "Created"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", {}, page.items.map((a) => row(a, names)))),
    pager(page));
    const busy = page.items.some((a) => a.status === "queued" || a.status === "running");
    clearTimeout(timer);
    if (busy) timer = setTimeout(load, 1500);
  }

  function row(a, names) {
    const s = a.summary || {};
    const edges = [...new Set((s.unstable_intervals || []).flatMap((i) => i.edges))];
    return h("tr", { class: a.flagged ? "flagged" : "" },
      h("td", {}, link(`/analyses/${a.id}`, `#${a.id}`)),
      h("td", {}, link(`/analyses/${a.id}`, names.get(a.trajectory_id) || `trajectory ${a.trajectory_id}`)),
      h("td", {}, verdictBadge(a), a.status === "running" ? h("progress", { value: a.progress, max: 1, "aria-label": "progress" }) : "",
        a.status === "failed" ? failReason(a) : ""),
      h("td", { class: "num" }, fmt(a.min_alpha_hat)),
      h("td", { class: "num" }, fmt(a.min_margin_mm)),
      h("td", {}, edges.length ? edges.map((e) => `e${e}`).join(" → ") : (a.status === "done" ? "none" : "–")),
      h("td", {}, a.review_state === "none" ? h("span", { class: "muted" }, "–") : badge(a.review_state)),
      h("td", {}, fmtTime(a.created_at)));
  }

  // why it failed, shortened for the list (the analysis page shows all of it)
  function failReason(a) {
    const text = a.error?.message || "no reason recorded";
    const short = text.length > 140 ? `${text.slice(0, 139)}…` : text;
    return h("div", { class: "fail-reason", title: text }, short);
  }

  function pager(page) {
    if (page.total <= PAGE) return h("p", { class: "muted" }, `${page.total} analyses`);
    const go = (off) => () => { state.offset = off; load(); };
    return h("div", { class: "pager" },
      h("button", { type: "button", disabled: page.offset === 0, onclick: go(Math.max(0, page.offset - PAGE)) }, "← Newer"),
      h("span", {}, `${page.offset + 1}–${Math.min(page.offset + PAGE, page.total)} of ${page.total}`),
      h("button", { type: "button", disabled: page.offset + PAGE >= page.total, onclick: go(page.offset + PAGE) }, "Older →"));
  }

  await load();
  return () => clearTimeout(timer);
}
