// A system's support polygon drawn from above (x_b forward = up, y_b left = left), each edge
// labelled e1…em with its inertia, beside the tables of its edges and points: one drawing for
// MDH and URDF systems alike.
import { edgeDirection, fmt, h } from "./dom.js";
import { tidy } from "./urdf.js";

const num = (x, d = 4) => h("td", { class: "num" }, fmt(x, d));
const table = (cls, head, rows) => h("div", { class: "table-wrap" }, h("table", { class: `list ${cls}` },
  h("thead", {}, h("tr", {}, head.map((t) => h("th", { scope: "col" }, t)))), h("tbody", {}, rows)));

// The heading, the drawing and the tables; [] for fewer than three points.
export function polygonSection(platform) {
  const poly = platform?.support_polygon || [];
  if (poly.length < 3) return [];
  const inertia = platform.edge_inertia || [];
  const edgeRows = poly.map((a, i) => {
    const b = poly[(i + 1) % poly.length];
    return h("tr", { "data-edge": i + 1 }, h("td", {}, `e${i + 1}`), h("td", {}, `p${i + 1} → p${(i + 1) % poly.length + 1}`), h("td", {}, edgeDirection(poly, i + 1)),
      num(Math.hypot(b[0] - a[0], b[1] - a[1]), 3), num(inertia[i], 5));
  });
  return [h("h4", {}, "Support polygon (S_b, seen from above; edge i runs from point i to point i + 1)"),
    h("div", { class: "polygon-block" }, polygonSvg(poly, inertia),
      h("div", { class: "polygon-tables" },
        table("edges", ["edge", "points", "side", "length (m)", "edge inertia (kg·m²)"], edgeRows),
        table("points", ["point", "x (m)", "y (m)", "z (m)"], poly.map((p, i) => h("tr", {}, h("td", {}, `p${i + 1}`), ...p.map((x) => num(tidy(x))))))))];
}

const NS = "http://www.w3.org/2000/svg";
function svg(tag, attrs, text) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (text !== undefined) el.textContent = text;
  return el;
}

// Each edge's label and inertia sit outside the polygon, off the edge's midpoint along the
// outward direction: anchored at their start on the right, their end on the left, and above
// the point for an upper edge, so that no text lies on an edge.
function polygonSvg(poly, inertia) {
  const xs = poly.map((p) => p[0]), ys = poly.map((p) => p[1]);
  const cx = (Math.max(...xs) + Math.min(...xs)) / 2, cy = (Math.max(...ys) + Math.min(...ys)) / 2;
  const scale = 140 / Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys));
  const pt = (p) => [-(p[1] - cy) * scale, -(p[0] - cx) * scale];
  const root = svg("svg", { viewBox: "-150 -125 300 250", role: "img", class: "support-polygon",
    "aria-label": `support polygon with ${poly.length} edges, seen from above, front up` });
  root.append(svg("polygon", { points: poly.map((p) => pt(p).join(",")).join(" "), class: "area" }));
  root.append(svg("text", { x: 0, y: -112, "text-anchor": "middle", class: "axis-label" }, "front (x_b) ↑"));
  poly.forEach((p, i) => {
    const [a, b] = [pt(p), pt(poly[(i + 1) % poly.length])];
    root.append(svg("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], class: "edge", "data-edge": i + 1 }));
    const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
    const len = Math.hypot(mid[0], mid[1]) || 1;
    const [ux, uy] = [mid[0] / len, mid[1] / len];
    const [x, y] = [mid[0] + ux * 8, mid[1] + uy * 8];
    const anchor = ux > 0.4 ? "start" : ux < -0.4 ? "end" : "middle";
    const top = uy < -0.4 ? y - 12 : uy > 0.4 ? y + 10 : y - 1; // the label's baseline
    root.append(svg("text", { x, y: top, "text-anchor": anchor, class: "edge-label" }, `e${i + 1}`),
      svg("text", { x, y: top + 10, "text-anchor": anchor, class: "edge-inertia" }, inertia[i] !== undefined ? `${fmt(inertia[i], 5)} kg·m²` : ""));
  });
  poly.forEach((p) => { const [x, y] = pt(p); root.append(svg("circle", { cx: x, cy: y, r: 2.5, class: "vertex" })); });
  return h("figure", { class: "polygon-figure" }, root, h("figcaption", { class: "muted small" }, "edge inertia: the lower subsystem's about that edge"));
}
