// Review history: every decision, newest first; search by trajectory or reviewer, sort, pages.
import { api } from "../api.js";
import { badge, empty, fmtTime, h, link } from "../dom.js";
import { listLoader, listState, listTable, searchBox } from "../revisions.js";

const PAGE = 50;
const COLUMNS = [["When", "created_at"], ["Reviewer", "username"], ["Decision", "decision"], ["Analysis", "analysis_id"],
  ["Trajectory", "trajectory_name"], ["Comment", null]];

export async function render(root) {
  const { state, save } = listState(["q", "sort", "decision"], PAGE);
  const decision = h("select", { id: "decision", "aria-label": "decision filter",
    onchange: () => { state.decision = decision.value; state.offset = 0; load(true); } },
  [["", "all decisions"], ["approved", "approved"], ["changes_requested", "changes requested"], ["rejected", "rejected"]]
    .map(([v, t]) => h("option", { value: v, selected: state.decision === v }, t)));
  const search = searchBox("search", "Search by trajectory or reviewer", state.q, (v) => { state.q = v; state.offset = 0; load(false); });
  const out = h("div", { class: "list-body" });
  root.append(h("div", { class: "page-head" }, h("h1", {}, "Review history")),
    h("form", { class: "filters", role: "search", onsubmit: (e) => e.preventDefault() }, search, decision),
    h("section", { class: "card" }, out));
  const { load, cancel } = listLoader("/reviews", state, save, (page) => {
    if (!page.items.length) {
      out.replaceChildren(state.q || state.decision ? empty("No review matches.")
        : empty("No reviews yet.", h("p", {}, link("/analyses?review_state=pending", "Flagged analyses waiting for review"))));
      return;
    }
    out.replaceChildren(...listTable(page, { name: "reviews", what: "reviews", columns: COLUMNS, state, reload: load,
      row: (r) => h("tr", { "data-id": r.id }, h("td", {}, fmtTime(r.created_at)), h("td", { class: "name" }, r.username),
        h("td", {}, badge(r.decision)), h("td", {}, link(`/analyses/${r.analysis_id}`, `#${r.analysis_id}`)),
        h("td", {}, link(`/trajectories/${r.trajectory_id}`, r.trajectory_name)), h("td", { class: "comment" }, r.comment || "–")) }));
  });
  await load(false);
  return cancel;
}
