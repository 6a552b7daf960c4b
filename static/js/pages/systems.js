// Systems: name, model (MDH chain or URDF tree), revisions, joints, support-polygon edges, the
// warning threshold; for admins, a system imported from a robot description package.
import { api } from "../api.js";
import { empty, fmtTime, h, link } from "../dom.js";
import { packageForm } from "../package_form.js";
import { coordinates } from "../urdf.js";

const joints = (doc) => (doc.arm?.tree ? coordinates(doc.arm.tree).length : (doc.arm?.joints || doc.arm?.dh || []).length) || "–";

export async function render(root, _params, ctx) {
  const page = await api("/systems?limit=500");
  root.append(h("div", { class: "page-head" }, h("h1", {}, "Systems")),
    page.items.length ? h("section", { class: "card" }, h("div", { class: "table-wrap" }, h("table", { class: "list" },
      h("thead", {}, h("tr", {}, ["#", "Name", "Model", "Revisions", "Joints", "Edges", "Warning threshold", "Created"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", {}, page.items.map((s) => h("tr", { "data-id": s.id }, h("td", {}, link(`/systems/${s.id}`, `#${s.id}`)), h("td", { class: "name" }, link(`/systems/${s.id}`, s.name)),
        h("td", {}, s.latest.document.arm?.tree ? "URDF tree" : "MDH chain"),
        h("td", { class: "num" }, s.revisions.length), h("td", { class: "num" }, joints(s.latest.document)),
        h("td", { class: "num" }, s.latest.document.platform?.support_polygon?.length ?? "–"),
        h("td", {}, s.latest.warn_alpha_hat !== null ? `α̂ < ${s.latest.warn_alpha_hat}` : s.latest.warn_margin_mm !== null ? `< ${s.latest.warn_margin_mm} mm` : "–"),
        h("td", {}, fmtTime(s.created_at))))))))
      : empty("No system yet."));
  if (ctx.user.role === "admin") {
    root.append(packageForm({
      path: "/systems/package", title: "Import a robot description package", submit: "Import", withName: true,
      intro: "A URDF with its meshes becomes a system: its kinematic tree, the support polygon of the contact links, the platform's mass and inertia, and the URDF's inertials as the system's parameter set.",
      doneText: (s) => `System #${s.id} “${s.name}” imported`,
      onDone: (s) => ctx.navigate(`/systems/${s.id}`),
    }));
  }
}
