// Analyses list: failed (with the reason), then flagged and pending first, verdict badges, min α̂,
// critical edges, filters; search by trajectory name, sortable columns, paging (all in the URL).
import { api } from "../api.js";
import { badge, empty, fmt, fmtTime, h, link, verdictBadge } from "../dom.js";
import { trajectoryNames } from "../names.js";
import { listLoader, listState, listTable, searchBox } from "../revisions.js";

const PAGE = 50;
const COLUMNS = [["#", "id"], ["Trajectory", "trajectory_name"], ["Verdict", "status"], ["min α̂", "min_alpha_hat", "num"],
  ["min margin (mm)", "min_margin_mm", "num"], ["Critical edges", null], ["Review", "review_state"], ["Created", "created_at"]];

export async function render(root) {
  const { state, save } = listState(["q", "sort", "verdict", "review_state", "flagged"], PAGE);
  const select = (name, label, options) => h("label", {}, label + " ",
    h("select", { name, onchange: (e) => { state[name] = e.target.value; state.offset = 0; load(true); } },
      options.map(([v, t]) => h("option", { value: v, selected: state[name] === v }, t))));
  const body = h("div", { class: "list-body" }, h("p", { class: "loading" }, "Loading analyses…"));
  root.append(
    h("div", { class: "page-head" }, h("h1", {}, "Analyses"),
      h("a", { href: "/trajectories", "data-link": true, class: "button primary" }, "Upload a trajectory")),
    h("form", { class: "filters", role: "search", onsubmit: (e) => e.preventDefault() },
      searchBox("search", "Search by trajectory name", state.q, (v) => { state.q = v; state.offset = 0; load(false); }),
      select("verdict", "Verdict", [["", "any"], ["unstable", "unstable"], ["stable", "stable"]]),
      select("review_state", "Review", [["", "any"], ["pending", "waiting for review"], ["approved", "approved"],
        ["rejected", "rejected"], ["changes_requested", "changes requested"], ["none", "not flagged"]]),
      select("flagged", "Flagged", [["", "any"], ["true", "flagged only"], ["false", "not flagged"]])),
    body);

  let timer = null;
  const flaggedFirst = () => (state.sort ? {} : { order: "flagged_first" });
  const { load, cancel } = listLoader("/analyses", state, save, async (page, current) => {
    const names = await trajectoryNames(page.items.map((a) => a.trajectory_id));
    if (!current()) return; // a newer search or sort is on its way
    clearTimeout(timer);
    if (!page.items.length) {
      body.replaceChildren(empty(state.q || state.verdict || state.review_state || state.flagged
        ? "No analysis matches these filters." : "No analyses yet.",
        h("p", {}, link("/trajectories", "Upload a trajectory"), " to analyse it.")));
      return;
    }
    body.replaceChildren(
      h("p", { class: "muted small sort-note" }, state.sort ? "" : "Failed first (with the reason), then waiting for review, then flagged; press a column to sort by it."),
      ...listTable(page, { name: "analyses", what: "analyses", columns: COLUMNS, state, reload: load, row: (a) => row(a, names) }));
    const busy = page.items.some((a) => a.status === "queued" || a.status === "running");
    if (busy) timer = setTimeout(() => load(false), 1500);
  }, flaggedFirst);

  function row(a, names) {
    const s = a.summary || {};
    const edges = [...new Set((s.unstable_intervals || []).flatMap((i) => i.edges))];
    return h("tr", { class: a.flagged ? "flagged" : "", "data-id": a.id },
      h("td", {}, link(`/analyses/${a.id}`, `#${a.id}`)),
      h("td", { class: "name" }, link(`/analyses/${a.id}`, names.get(a.trajectory_id) || `trajectory ${a.trajectory_id}`)),
      h("td", {}, verdictBadge(a), a.status === "running" ? h("progress", { value: a.progress, max: 1, "aria-label": "progress" }) : "",
        a.status === "failed" ? failReason(a) : ""),
      h("td", { class: "num", "data-value": a.min_alpha_hat ?? "" }, fmt(a.min_alpha_hat)),
      h("td", { class: "num", "data-value": a.min_margin_mm ?? "" }, fmt(a.min_margin_mm)),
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

  await load(false);
  return () => { clearTimeout(timer); cancel(); };
}
