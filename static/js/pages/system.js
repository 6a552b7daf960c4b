// One system: its revisions, each shown as tables (an MDH arm: its modified DH parameters with
// units, the mount; a URDF tree: tree_view.js; then the support polygon drawn from above with
// its edges and their inertias, the lower bodies), the raw JSON one click away, a diff of two
// revisions, a new revision (a JSON document, or for admins a robot description package).
import { api } from "../api.js";
import { badge, fmt, h, link } from "../dom.js";
import { packageForm } from "../package_form.js";
import { revisionsView } from "../revisions.js";
import { polygonSection } from "../support_polygon.js";
import { isTreeSystem, treeSystemView } from "../tree_view.js";

export async function render(root, [idText], ctx) {
  const id = Number(idText);
  const draw = async () => {
    const s = await api(`/systems/${id}`);
    const kind = {
      base: "/systems",
      fetchRevision: (n) => api(`/systems/${id}/revisions/${n}`),
      docView: (rev) => systemView(rev),
      extraFields: (rec) => {
        const mk = (fid, label, value) => {
          const el = h("input", { id: fid, type: "number", step: "any", value: value ?? "" });
          return { el: h("label", { for: fid }, label, " ", el), input: el };
        };
        return [mk("warn-alpha", "Warn when min α̂ is below", rec.latest.warn_alpha_hat), mk("warn-mm", "or when the margin is below (mm)", rec.latest.warn_margin_mm)];
      },
      bodyFor: (doc, comment, extra) => ({
        document: doc, comment: comment || null,
        warn_alpha_hat: extra[0].input.value === "" ? null : Number(extra[0].input.value),
        warn_margin_mm: extra[1].input.value === "" ? null : Number(extra[1].input.value),
      }),
    };
    root.replaceChildren(h("div", { class: "page-head" }, h("div", {}, h("p", { class: "crumbs" }, link("/systems", "Systems"), " / ", `#${id}`), h("h1", {}, s.name)),
      isTreeSystem(s.latest.document) ? h("span", { class: "muted" }, "URDF kinematic tree") : ""),
    ...revisionsView(s, kind, ctx, draw), ...(ctx.user.role === "admin" ? [packageRevisionForm(s, draw)] : []));
  };
  await draw();
}

const num = (x, d = 4) => h("td", { class: "num" }, fmt(x, d));
const table = (cls, head, rows) => h("div", { class: "table-wrap" }, h("table", { class: `list ${cls}` },
  h("thead", {}, h("tr", {}, head.map((t) => h("th", { scope: "col" }, t)))), h("tbody", {}, rows)));

// A new revision from a robot description package, its options those of the latest revision.
function packageRevisionForm(s, draw) {
  const src = s.latest.document.source || {};
  return packageForm({
    path: `/systems/${s.id}/revisions/package`, title: "New revision from a robot description package", submit: "Import as a new revision",
    intro: "The package's URDF becomes the next revision (and its inertials a parameter set of this system); existing analyses keep the revision they used.",
    prefill: { contacts: src.contacts || s.latest.document.platform?.contacts, urdf: src.urdf, base_link: src.base_link, hold: src.hold,
      warn_alpha_hat: s.latest.warn_alpha_hat, warn_margin_mm: s.latest.warn_margin_mm },
    doneText: (x) => `Revision ${x.latest.revision} imported`,
    onDone: () => draw(),
  });
}

const flagText = (rev) => [rev.warn_alpha_hat != null ? `min α̂ ${rev.warn_alpha_hat}` : "", rev.warn_margin_mm != null ? `margin ${rev.warn_margin_mm} mm` : ""].filter(Boolean).join(" or ") || "only when unstable";

function systemView(rev) {
  if (isTreeSystem(rev.document)) return treeSystemView(rev, flagText(rev));
  const doc = rev.document || {};
  const arm = doc.arm || {}, platform = doc.platform || {}, mount = doc.mount || {};
  const names = arm.joint_names || [];
  const dh = arm.dh || [];
  const parts = [h("dl", { class: "kv" },
    h("dt", {}, "gravity"), h("dd", {}, `${fmt(doc.gravity ?? 9.81, 4)} m/s²`),
    h("dt", {}, "flag below"), h("dd", {}, flagText(rev)))];
  parts.push(h("h4", {}, "Arm: modified DH (Khalil–Kleinfinger), T = RotX(α) TransX(d) RotZ(q + θ offset) TransZ(r)"),
    dh.length ? table("mdh", ["joint", "name", "α (rad)", "d (m)", "θ offset (rad)", "r (m)"],
      [...dh.map((row, i) => h("tr", {}, h("td", {}, String(i + 1)), h("td", {}, names[i] || "–"), ...row.map((x) => num(x)))),
        ...(arm.flange ? [h("tr", { class: "flange" }, h("td", {}, "flange"), h("td", {}, "–"), ...arm.flange.map((x) => num(x)))] : [])])
      : h("p", { class: "muted" }, "No DH table in this document."));
  if (mount.R_b_0 || mount.p_b_0) {
    parts.push(h("h4", {}, "Mount: the arm base S₀ in the platform frame S_b"),
      table("mount", ["", "x₀", "y₀", "z₀", "p_b_0 (m)"], ["x_b", "y_b", "z_b"].map((axis, i) =>
        h("tr", {}, h("th", { scope: "row" }, axis), ...(mount.R_b_0?.[i] || [null, null, null]).map((x) => num(x)), num(mount.p_b_0?.[i])))));
  }
  parts.push(...polygonSection(platform));
  const bodies = platform.bodies || [];
  if (bodies.length) {
    parts.push(h("h4", {}, "Lower bodies"), table("bodies", ["body", "mass (kg)", "COM x (m)", "COM y (m)", "COM z (m)", "note"],
      bodies.map((b) => h("tr", {}, h("td", {}, b.name || "–", b.assumed ? [" ", badge("assumed")] : ""), num(b.mass), ...(b.com || [null, null, null]).map((x) => num(x)), h("td", { class: "comment" }, b.note || "")))));
  }
  if (platform.assumptions?.length) parts.push(h("h4", {}, "Assumptions"), h("ul", {}, platform.assumptions.map((a) => h("li", {}, a))));
  return h("div", { class: "doc-tables system-tables" }, ...parts);
}
