// One system: its revisions, each shown as tables (the arm's modified DH parameters with
// units, the mount, the support polygon drawn from above with its edges and their inertias,
// the lower bodies), the raw JSON one click away, a diff of two revisions, a new revision.
import { api } from "../api.js";
import { badge, edgeDirection, fmt, h, link } from "../dom.js";
import { revisionsView } from "../revisions.js";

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
    root.replaceChildren(h("div", { class: "page-head" }, h("div", {}, h("p", { class: "crumbs" }, link("/systems", "Systems"), " / ", `#${id}`), h("h1", {}, s.name))),
      ...revisionsView(s, kind, ctx, draw));
  };
  await draw();
}

const num = (x, d = 4) => h("td", { class: "num" }, fmt(x, d));
const table = (cls, head, rows) => h("div", { class: "table-wrap" }, h("table", { class: `list ${cls}` },
  h("thead", {}, h("tr", {}, head.map((t) => h("th", { scope: "col" }, t)))), h("tbody", {}, rows)));

function systemView(rev) {
  const doc = rev.document || {};
  const arm = doc.arm || {}, platform = doc.platform || {}, mount = doc.mount || {};
  const names = arm.joint_names || [];
  const dh = arm.dh || [];
  const parts = [h("dl", { class: "kv" },
    h("dt", {}, "gravity"), h("dd", {}, `${fmt(doc.gravity ?? 9.81, 4)} m/s²`),
    h("dt", {}, "flag below"), h("dd", {}, [rev.warn_alpha_hat != null ? `min α̂ ${rev.warn_alpha_hat}` : "", rev.warn_margin_mm != null ? `margin ${rev.warn_margin_mm} mm` : ""].filter(Boolean).join(" or ") || "only when unstable"))];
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
  const poly = platform.support_polygon || [];
  if (poly.length >= 3) {
    const inertia = platform.edge_inertia || [];
    const edgeRows = poly.map((a, i) => {
      const b = poly[(i + 1) % poly.length];
      return h("tr", { "data-edge": i + 1 }, h("td", {}, `e${i + 1}`), h("td", {}, `p${i + 1} → p${(i + 1) % poly.length + 1}`), h("td", {}, edgeDirection(poly, i + 1)),
        num(Math.hypot(b[0] - a[0], b[1] - a[1]), 3), num(inertia[i], 5));
    });
    parts.push(h("h4", {}, "Support polygon (S_b, seen from above; edge i runs from point i to point i + 1)"),
      h("div", { class: "polygon-block" }, polygonSvg(poly, inertia),
        h("div", { class: "polygon-tables" },
          table("edges", ["edge", "points", "side", "length (m)", "edge inertia (kg·m²)"], edgeRows),
          table("points", ["point", "x (m)", "y (m)", "z (m)"], poly.map((p, i) => h("tr", {}, h("td", {}, `p${i + 1}`), ...p.map((x) => num(x))))))));
  }
  const bodies = platform.bodies || [];
  if (bodies.length) {
    parts.push(h("h4", {}, "Lower bodies"), table("bodies", ["body", "mass (kg)", "COM x (m)", "COM y (m)", "COM z (m)", "note"],
      bodies.map((b) => h("tr", {}, h("td", {}, b.name || "–", b.assumed ? [" ", badge("assumed")] : ""), num(b.mass), ...(b.com || [null, null, null]).map((x) => num(x)), h("td", { class: "comment" }, b.note || "")))));
  }
  if (platform.assumptions?.length) parts.push(h("h4", {}, "Assumptions"), h("ul", {}, platform.assumptions.map((a) => h("li", {}, a))));
  return h("div", { class: "doc-tables system-tables" }, ...parts);
}

// The support polygon from above (x_b forward = up, y_b left = left), each edge labelled
// e1…em with its inertia.
const NS = "http://www.w3.org/2000/svg";
function svg(tag, attrs, text) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (text !== undefined) el.textContent = text;
  return el;
}

function polygonSvg(poly, inertia) {
  const xs = poly.map((p) => p[0]), ys = poly.map((p) => p[1]);
  const cx = (Math.max(...xs) + Math.min(...xs)) / 2, cy = (Math.max(...ys) + Math.min(...ys)) / 2;
  const scale = 140 / Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys));
  const pt = (p) => [-(p[1] - cy) * scale, -(p[0] - cx) * scale];
  const root = svg("svg", { viewBox: "-130 -125 260 250", role: "img", class: "support-polygon",
    "aria-label": `support polygon with ${poly.length} edges, seen from above, front up` });
  root.append(svg("polygon", { points: poly.map((p) => pt(p).join(",")).join(" "), class: "area" }));
  root.append(svg("text", { x: 0, y: -112, "text-anchor": "middle", class: "axis-label" }, "front (x_b) ↑"));
  poly.forEach((p, i) => {
    const [a, b] = [pt(p), pt(poly[(i + 1) % poly.length])];
    root.append(svg("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "edge", "data-edge": i + 1 }));
    const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
    const len = Math.hypot(mid[0], mid[1]) || 1;
    const [lx, ly] = [mid[0] + (mid[0] / len) * 20, mid[1] + (mid[1] / len) * 16];
    root.append(svg("text", { x: lx, y: ly, "text-anchor": "middle", class: "edge-label" }, `e${i + 1}`),
      svg("text", { x: lx, y: ly + 10, "text-anchor": "middle", class: "edge-inertia" }, inertia[i] !== undefined ? `${fmt(inertia[i], 5)} kg·m²` : ""));
    root.append(svg("circle", { cx: a[0], cy: a[1], r: 2.5, class: "vertex" }));
  });
  return h("figure", { class: "polygon-figure" }, root, h("figcaption", { class: "muted small" }, "edge inertia: the lower subsystem's about that edge"));
}
