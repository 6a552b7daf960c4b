// Compare two or more analyses of one system: α̂(t) overlaid (in seconds or in normalised time
// t / T, since the motions' durations differ) and the minimum margin of each support edge
// (grouped bars and a table). Analyses of different systems are refused with a message.
import { api } from "../api.js";
import { edgeDirection, fmt, h, link, verdictBadge } from "../dom.js";
import { exportPng } from "../export.js";
import { fetchWindow, hLines } from "../plot.js";

// distinct from one another and from the red zero line (Okabe-Ito blue, vermilion-free set)
const COLOURS = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#111111", "#8B5A2B", "#7C3AED"];
const SVG = "http://www.w3.org/2000/svg";

function parseIds() {
  const raw = new URLSearchParams(location.search).get("ids") || "";
  return [...new Set(raw.split(/[\s,]+/).filter(Boolean).map(Number))].filter((n) => Number.isInteger(n) && n > 0);
}

export async function render(root, _params, ctx) {
  const ids = parseIds();
  const head = h("div", { class: "page-head" }, h("div", {},
    h("p", { class: "crumbs" }, link("/analyses", "Analyses"), " / compare"),
    h("h1", {}, "Compare analyses")));
  const formCard = h("section", { class: "card" });
  const body = h("div", { class: "compare" });
  root.append(head, formCard, body);
  formCard.append(await pickForm(ids, ctx));
  if (ids.length < 2) {
    body.append(h("p", { class: "muted" }, "Choose two or more analyses of the same system: the same motion at different durations, or before and after a parameter revision."));
    root.dataset.ready = "1";
    return null;
  }

  const analyses = await Promise.all(ids.map((id) => api(`/analyses/${id}`)));
  const notDone = analyses.filter((a) => a.status !== "done");
  if (notDone.length) {
    body.append(h("div", { class: "problem", role: "alert" }, h("p", {}, h("strong", {}, "Cannot compare yet: "),
      notDone.map((a) => `analysis #${a.id} is ${a.status}`).join("; "), ". Only finished analyses can be compared.")));
    root.dataset.ready = "1";
    return null;
  }
  const revIds = [...new Set(analyses.map((a) => a.system_revision_id))];
  const revs = new Map((await Promise.all(revIds.map((r) => api(`/system-revisions/${r}`)))).map((r) => [r.id, r]));
  const trajs = new Map((await Promise.all([...new Set(analyses.map((a) => a.trajectory_id))].map((t) => api(`/trajectories/${t}`)))).map((t) => [t.id, t]));
  const systems = [...new Set(analyses.map((a) => revs.get(a.system_revision_id).system_id))];
  if (systems.length > 1) {
    body.append(h("div", { class: "problem", role: "alert" },
      h("p", {}, h("strong", {}, "These analyses are of different systems"), " and cannot be compared: a margin or an α̂ means something else on another platform."),
      h("ul", {}, analyses.map((a) => {
        const r = revs.get(a.system_revision_id);
        return h("li", {}, link(`/analyses/${a.id}`, `#${a.id}`), ` ${trajs.get(a.trajectory_id).name}: system ${r.system_id} "${a.summary?.system || r.document.name}", revision ${r.revision}`);
      })),
      h("p", {}, "Choose analyses of one system (revisions of it may differ).")));
    root.dataset.ready = "1";
    return null;
  }

  const rows = analyses.map((a, i) => {
    const rev = revs.get(a.system_revision_id);
    const traj = trajs.get(a.trajectory_id);
    return { a, rev, traj, colour: COLOURS[i % COLOURS.length], label: `#${a.id} ${traj.name} (T = ${fmt(a.summary.duration_s, 4)} s, params rev ${a.parameter_set_revision_id})` };
  });
  const nEdges = Math.max(...rows.map((r) => r.rev.document.platform.support_polygon.length));
  const polygon = rows[0].rev.document.platform.support_polygon;
  const edgeName = (e) => `e${e}${edgeDirection(polygon, e) ? ` (${edgeDirection(polygon, e)})` : ""}`;
  const windows = await Promise.all(rows.map((r) => {
    const n = r.rev.document.platform.support_polygon.length;
    return fetchWindow(r.a.id, ["alpha_hat", ...Array.from({ length: n }, (_, i) => `M_${i + 1}`)], null, null);
  }));
  rows.forEach((r, i) => {
    const c = windows[i].columns;
    const W = r.a.summary.total_mass_kg * (r.rev.document.gravity ?? 9.81);
    r.t = c.t;
    r.alpha = c.alpha_hat;
    const t0 = c.t[0], T = c.t[c.t.length - 1] - t0 || 1;
    r.tn = c.t.map((t) => (t - t0) / T);
    // min/max per bucket keeps every extreme: the minimum of the window is the true minimum
    r.minMargin = Array.from({ length: nEdges }, (_, e) => {
      const col = c[`M_${e + 1}`];
      if (!col) return null;
      let m = Infinity;
      for (const v of col) if (v !== null && v < m) m = v;
      return m === Infinity ? null : (m / W) * 1000;
    });
  });

  body.append(summaryTable(rows));
  const xMode = h("select", { id: "compare-x", "aria-label": "x axis" },
    h("option", { value: "time" }, "time t (s)"), h("option", { value: "norm" }, "normalised time t / T (0–1)"));
  const plotEl = h("div", { class: "plot", id: "compare-alpha", "data-colours": JSON.stringify(rows.map((r) => r.colour)) });
  const pngBtn = h("button", { type: "button", class: "small", id: "compare-alpha-png" }, "PNG");
  const plotCard = h("section", { class: "card", "aria-label": "alpha hat overlaid" },
    h("div", { class: "plot-head" }, h("h2", {}, "α̂(t) overlaid"), h("div", { class: "row" }, h("label", {}, "x axis ", xMode), pngBtn)),
    plotEl, h("p", { class: "muted small" }, "Red line: α̂ = 0 (tips over). Long timelines are shown as min/max per bucket (no extreme hidden)."));
  body.append(plotCard);
  body.append(marginCard(rows, nEdges, edgeName));

  const warn = [...new Set(rows.map((r) => r.rev.warn_alpha_hat))];
  const width = () => Math.max(280, plotCard.clientWidth - 34);
  let plot = null;
  const draw = () => {
    const norm = xMode.value === "norm";
    const tables = rows.map((r) => [norm ? r.tn : r.t, r.alpha]);
    const data = uPlot.join(tables);
    if (plot) plot.destroy();
    plot = new uPlot({
      width: width(), height: 300,
      scales: { x: { time: false } },
      axes: [{ label: norm ? "t / T" : "t (s)" }, { label: "α̂ (1 = nominal)" }],
      series: [{ label: norm ? "t / T" : "t (s)", value: (u, v) => fmt(v, 4) },
        ...rows.map((r) => ({ label: r.label, stroke: r.colour, width: 2, spanGaps: true, value: (u, v) => fmt(v, 4) }))],
      hooks: { draw: [hLines(() => [{ y: 0, color: "#b91c1c", label: "α̂ = 0: tips over" },
        ...(warn.length === 1 && warn[0] !== null ? [{ y: warn[0], color: "#d97706", dash: [6, 4], label: `warning ${fmt(warn[0])}` }] : [])])] },
    }, data, plotEl);
    plotEl.dataset.x = norm ? "norm" : "time";
    plotEl.dataset.xmax = String(data[0][data[0].length - 1]);
  };
  draw();
  xMode.addEventListener("change", draw);
  pngBtn.addEventListener("click", () => exportPng(plot, `compare_${ids.join("_")}_alpha_hat.png`, `α̂ of analyses ${ids.map((i) => `#${i}`).join(", ")}`));
  const onResize = () => plot && plot.setSize({ width: width(), height: 300 });
  window.addEventListener("resize", onResize);
  root.dataset.ready = "1";
  return () => { window.removeEventListener("resize", onResize); if (plot) plot.destroy(); };
}

async function pickForm(ids, ctx) {
  const [page, trajs] = await Promise.all([api("/analyses?status=done&limit=500"), api("/trajectories?limit=500")]);
  const names = new Map(trajs.items.map((t) => [t.id, t.name]));
  const select = h("select", { id: "compare-pick", multiple: true, size: Math.min(8, Math.max(3, page.items.length)), "aria-describedby": "compare-pick-hint" },
    page.items.map((a) => h("option", { value: String(a.id), selected: ids.includes(a.id) },
      `#${a.id} ${names.get(a.trajectory_id) || `trajectory ${a.trajectory_id}`} — ${a.verdict}, min α̂ ${fmt(a.min_alpha_hat)}, system revision #${a.system_revision_id}, parameter revision #${a.parameter_set_revision_id}`)));
  const text = h("input", { id: "compare-ids", name: "ids", value: ids.join(","), placeholder: "3,4", inputmode: "numeric", pattern: "[0-9 ,]*" });
  select.addEventListener("change", () => { text.value = [...select.selectedOptions].map((o) => Number(o.value)).sort((x, y) => x - y).join(","); });
  const form = h("form", { class: "compare-form", action: "/compare", method: "get" },
    h("label", { for: "compare-pick" }, "Analyses"), select,
    h("p", { class: "muted small", id: "compare-pick-hint" }, "Ctrl/⌘-click or Shift-click to choose several; finished analyses, newest first."),
    h("div", { class: "row" }, h("label", { for: "compare-ids" }, "ids"), text, h("button", { type: "submit", class: "primary" }, "Compare")));
  form.addEventListener("submit", (e) => {
    e.preventDefault();
    const chosen = text.value.split(/[\s,]+/).filter(Boolean).join(",");
    ctx.navigate(`/compare?ids=${encodeURIComponent(chosen).replace(/%2C/g, ",")}`);
  });
  return form;
}

function summaryTable(rows) {
  return h("section", { class: "card", "aria-label": "analyses compared" }, h("div", { class: "table-wrap" }, h("table", { class: "list compare-list" },
    h("thead", {}, h("tr", {}, ["", "analysis", "trajectory", "T (s)", "verdict", "min α̂", "min margin", "system rev", "params rev", ""].map((x) => h("th", {}, x)))),
    h("tbody", {}, rows.map((r) => h("tr", {},
      h("td", {}, h("i", { class: "swatch", style: `background:${r.colour}` })),
      h("td", {}, link(`/analyses/${r.a.id}`, `#${r.a.id}`)), h("td", {}, r.traj.name),
      h("td", { class: "num" }, fmt(r.a.summary.duration_s, 4)), h("td", {}, verdictBadge(r.a)),
      h("td", { class: "num" }, `${fmt(r.a.summary.min_alpha_hat, 4)} at ${fmt(r.a.summary.t_min_alpha_hat, 4)} s`),
      h("td", { class: "num" }, `${fmt(r.a.summary.min_margin_mm, 4)} mm`),
      h("td", {}, `${r.rev.revision} (id ${r.rev.id})`), h("td", {}, `id ${r.a.parameter_set_revision_id}`),
      h("td", {}, link(`/analyses/${r.a.id}/report`, "record"))))))));
}

function marginCard(rows, nEdges, edgeName) {
  const table = h("table", { class: "list edge-margins" },
    h("thead", {}, h("tr", {}, h("th", {}, "edge"), rows.map((r) => h("th", { class: "num" }, h("i", { class: "swatch", style: `background:${r.colour}` }), ` #${r.a.id}`)))),
    h("tbody", {}, Array.from({ length: nEdges }, (_, e) => h("tr", {}, h("th", { scope: "row" }, edgeName(e + 1)),
      rows.map((r) => h("td", { class: `num${r.minMargin[e] !== null && r.minMargin[e] < 0 ? " negative" : ""}`, "data-analysis": String(r.a.id) },
        r.minMargin[e] === null ? "–" : `${fmt(r.minMargin[e], 4)} mm`))))));
  return h("section", { class: "card", "aria-label": "minimum margin per edge" },
    h("h2", {}, "Minimum margin per edge (mm)"), edgeBars(rows, nEdges, edgeName),
    h("div", { class: "table-wrap" }, table),
    h("p", { class: "muted small" }, "The smallest M_i / (m g) over each motion: below 0 the system tips over that edge."));
}

// Grouped bars: one group per edge, one bar per analysis (its colour), zero line; SVG, scales with the page.
function edgeBars(rows, nEdges, edgeName) {
  const vals = rows.flatMap((r) => r.minMargin.filter((v) => v !== null));
  const hi = Math.max(0, ...vals), lo = Math.min(0, ...vals);
  const W = 640, H = 220, L = 56, R = 8, T = 10, B = 26;
  const y = (v) => T + ((hi - v) / (hi - lo || 1)) * (H - T - B);
  const gw = (W - L - R) / nEdges, bw = Math.min(28, (gw * 0.8) / rows.length);
  const el = (tag, attrs, text) => {
    const n = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) n.setAttribute(k, v);
    if (text !== undefined) n.textContent = text;
    return n;
  };
  const svg = el("svg", { class: "edge-bars", viewBox: `0 0 ${W} ${H}`, role: "img", "aria-label": "minimum margin per edge, one bar per analysis" });
  for (const v of new Set([hi, 0, lo])) {
    svg.append(el("text", { x: L - 6, y: y(v) + 4, "text-anchor": "end", class: "tick" }, fmt(v, 3)));
  }
  for (let e = 0; e < nEdges; e++) {
    const x0 = L + e * gw + (gw - bw * rows.length) / 2;
    rows.forEach((r, i) => {
      const v = r.minMargin[e];
      if (v === null) return;
      const rect = el("rect", { x: x0 + i * bw, y: Math.min(y(v), y(0)), width: Math.max(1, bw - 2), height: Math.max(1, Math.abs(y(v) - y(0))), fill: r.colour, "data-analysis": String(r.a.id) });
      rect.append(el("title", {}, `#${r.a.id} ${edgeName(e + 1)}: ${fmt(v, 4)} mm`));
      svg.append(rect);
    });
    svg.append(el("text", { x: L + e * gw + gw / 2, y: H - 8, "text-anchor": "middle", class: "tick" }, `e${e + 1}`));
  }
  svg.append(el("line", { x1: L, x2: W - R, y1: y(0), y2: y(0), stroke: "#b91c1c", "stroke-width": 1.5 }));
  return svg;
}
