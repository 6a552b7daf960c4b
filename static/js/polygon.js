// Top view of the support polygon (platform frame S_b, x forward = up on screen, y left =
// left): each edge coloured by its margin at the cursor time, the critical edge drawn thick.
import { edgeDirection, fmt, h } from "./dom.js";
import { edgeColor } from "./names.js";

const NS = "http://www.w3.org/2000/svg";
const svg = (tag, attrs) => {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  return el;
};

export function marginColor(mm, warnMm) {
  if (mm === null || mm === undefined) return "#9ca3af";
  if (mm < 0) return "#dc2626";
  if (warnMm !== null && warnMm !== undefined && mm < warnMm) return "#f59e0b";
  return "#16a34a";
}

export class PolygonView {
  constructor(polygon, warnMm) {
    this.polygon = polygon;
    this.warnMm = warnMm;
    const xs = polygon.map((p) => p[0]), ys = polygon.map((p) => p[1]);
    const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys));
    this.scale = 150 / span;
    this.cx = (Math.max(...xs) + Math.min(...xs)) / 2;
    this.cy = (Math.max(...ys) + Math.min(...ys)) / 2;
    this.root = svg("svg", { viewBox: "-110 -110 220 220", role: "img", "aria-label": "support polygon, top view", class: "polygon-view" });
    this.root.append(svg("text", { x: 0, y: -96, "text-anchor": "middle", class: "axis-label" }));
    this.root.lastChild.textContent = "front (x_b)";
    this.edges = polygon.map((_, i) => {
      const [a, b] = [this.pt(polygon[i]), this.pt(polygon[(i + 1) % polygon.length])];
      const line = svg("line", { x1: a[0], y1: a[1], x2: b[0], y2: b[1], "stroke-width": 4, stroke: "#9ca3af", "stroke-linecap": "round", "data-edge": i + 1 });
      const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
      const len = Math.hypot(mid[0], mid[1]) || 1;
      // the label in the edge's plot colour (names.js palette), as the 3D scene's key dots
      const label = svg("text", { x: mid[0] + (mid[0] / len) * 14, y: mid[1] + (mid[1] / len) * 14 + 4, "text-anchor": "middle", class: "edge-label", style: `fill:${edgeColor(i + 1)}` });
      label.textContent = `e${i + 1}`;
      this.root.append(line, label);
      return line;
    });
    this.readout = h("p", { class: "small polygon-readout", "aria-live": "off" }, "Move the cursor over the timeline.");
    this.el = h("figure", { class: "polygon" }, this.root, this.readout);
  }

  // S_b (x forward, y left) -> screen (x right, y down): forward is up, left is left.
  pt(p) {
    return [-(p[1] - this.cy) * this.scale, -(p[0] - this.cx) * this.scale];
  }

  // margins_mm: per-edge margins at the cursor sample; critical: 1-based edge.
  update(t, marginsMm, critical) {
    this.edges.forEach((line, i) => {
      const mm = marginsMm[i];
      line.setAttribute("stroke", marginColor(mm, this.warnMm));
      line.setAttribute("stroke-width", i + 1 === critical ? 10 : 4);
      line.dataset.margin = mm === null ? "" : String(mm);
    });
    const mm = marginsMm[critical - 1];
    this.readout.textContent = `t = ${fmt(t, 4)} s: critical edge e${critical} (${edgeDirection(this.polygon, critical)}), margin ${fmt(mm, 3)} mm`;
    this.root.dataset.critical = String(critical);
  }
}
