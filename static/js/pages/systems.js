// Systems: name, revisions, joints, support-polygon edges, the warning threshold.
import { api } from "../api.js";
import { empty, fmtTime, h, link } from "../dom.js";

export async function render(root) {
  const page = await api("/systems?limit=500");
  root.append(h("div", { class: "page-head" }, h("h1", {}, "Systems")),
    page.items.length ? h("section", { class: "card" }, h("div", { class: "table-wrap" }, h("table", { class: "list" },
      h("thead", {}, h("tr", {}, ["#", "Name", "Revisions", "Joints", "Edges", "Warning threshold", "Created"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", {}, page.items.map((s) => h("tr", {}, h("td", {}, link(`/systems/${s.id}`, `#${s.id}`)), h("td", {}, link(`/systems/${s.id}`, s.name)),
        h("td", { class: "num" }, s.revisions.length), h("td", { class: "num" }, (s.latest.document.arm?.joints || s.latest.document.arm?.dh || []).length || "–"),
        h("td", { class: "num" }, s.latest.document.platform?.support_polygon?.length ?? "–"),
        h("td", {}, s.latest.warn_alpha_hat !== null ? `α̂ < ${s.latest.warn_alpha_hat}` : s.latest.warn_margin_mm !== null ? `< ${s.latest.warn_margin_mm} mm` : "–"),
        h("td", {}, fmtTime(s.created_at))))))))
      : empty("No system yet."));
}
