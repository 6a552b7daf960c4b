// Parameter sets: name, system, form, revisions, label.
import { api } from "../api.js";
import { empty, fmtTime, h, link } from "../dom.js";

export async function render(root) {
  const page = await api("/parameter-sets?limit=500");
  root.append(h("div", { class: "page-head" }, h("h1", {}, "Parameter sets")),
    page.items.length ? h("section", { class: "card" }, h("div", { class: "table-wrap" }, h("table", { class: "list" },
      h("thead", {}, h("tr", {}, ["#", "Name", "System", "Form", "Revisions", "Label", "Created"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", {}, page.items.map((p) => h("tr", {}, h("td", {}, link(`/parameter-sets/${p.id}`, `#${p.id}`)), h("td", {}, link(`/parameter-sets/${p.id}`, p.name)),
        h("td", {}, link(`/systems/${p.system_id}`, `system #${p.system_id}`)), h("td", {}, p.latest.form), h("td", { class: "num" }, p.revisions.length),
        h("td", {}, p.latest.label || "–"), h("td", {}, fmtTime(p.created_at))))))))
      : empty("No parameter set yet."));
}
