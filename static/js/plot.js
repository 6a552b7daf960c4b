// Timeline plots with uPlot: decimated windows from the API, zoom to full resolution.
import { api } from "./api.js";
import { edgeColor } from "./names.js";

const MAX_POINTS = 1600;

// Fetch a window of columns; null bounds = the whole timeline.
export function fetchWindow(id, columns, tMin, tMax, signal) {
  const p = new URLSearchParams({ columns: columns.join(","), max_points: MAX_POINTS });
  if (tMin !== null && tMin !== undefined) p.set("t_min", tMin);
  if (tMax !== null && tMax !== undefined) p.set("t_max", tMax);
  return api(`/analyses/${id}/timeline/window?${p}`, { signal });
}

// Shade unstable segments, coloured by critical edge, behind the series.
export function shadeSegments(getSegments) {
  return (u) => {
    const { ctx } = u;
    const top = u.bbox.top, height = u.bbox.height;
    ctx.save();
    ctx.globalAlpha = 0.22;
    for (const s of getSegments()) {
      const x0 = u.valToPos(s.t_start, "x", true), x1 = u.valToPos(s.t_end, "x", true);
      const l = Math.max(x0, u.bbox.left), r = Math.min(Math.max(x1, x0 + 1), u.bbox.left + u.bbox.width);
      if (r <= l) continue;
      ctx.fillStyle = edgeColor(s.edge);
      ctx.fillRect(l, top, r - l, height);
    }
    ctx.restore();
  };
}

// Horizontal reference lines [{y, color, dash, label}] on the scale "y".
export function hLines(getLines) {
  return (u) => {
    const { ctx } = u;
    ctx.save();
    for (const ln of getLines()) {
      if (ln.y === null || ln.y === undefined) continue;
      const y = u.valToPos(ln.y, ln.scale || "y", true);
      if (y < u.bbox.top || y > u.bbox.top + u.bbox.height) continue;
      ctx.strokeStyle = ln.color;
      ctx.lineWidth = 1.5 * devicePixelRatio;
      ctx.setLineDash((ln.dash || []).map((d) => d * devicePixelRatio));
      ctx.beginPath();
      ctx.moveTo(u.bbox.left, y);
      ctx.lineTo(u.bbox.left + u.bbox.width, y);
      ctx.stroke();
      if (ln.label) {
        ctx.setLineDash([]);
        ctx.fillStyle = ln.color;
        ctx.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
        ctx.textAlign = "right";
        ctx.fillText(ln.label, u.bbox.left + u.bbox.width - 6 * devicePixelRatio, y - 4 * devicePixelRatio);
      }
    }
    ctx.restore();
  };
}

// A group of plots sharing the x axis: cursor sync, zoom sync, refetch on zoom.
export class PlotGroup {
  constructor(id, onData) {
    this.id = id;
    this.plots = [];
    this.onData = onData; // (window) -> void : distribute columns to plots
    this.columns = [];
    this.busy = false;
    this.full = null;
    this.abort = null;
    this.timer = null;
    this.syncing = false;
    this.range = null; // the zoomed x range {min, max} (s), null: the whole timeline
  }

  add(plot, columns) {
    this.plots.push(plot);
    this.columns.push(...columns);
  }

  async load(tMin = null, tMax = null) {
    if (this.abort) this.abort.abort();
    this.abort = new AbortController();
    const w = await fetchWindow(this.id, [...new Set(this.columns)], tMin, tMax, this.abort.signal);
    const whole = tMin === null && tMax === null;
    if (whole) this.full = w;
    this.range = whole ? null : { min: tMin, max: tMax };
    this.apply(w, whole);
    return w;
  }

  // New data into the plots; the scale changes this causes are not user zooms.
  apply(w, reset) {
    if (reset) this.range = null;
    this.syncing = true;
    try { this.onData(w, reset); } finally { this.syncing = false; }
  }

  // Put data into one plot of the group: the whole timeline resets the scales; a zoomed
  // window keeps the x range the user chose (s). uPlot's setData(data, false) keeps the old
  // data's index window (i0, i1), which points past the end of a shorter window's arrays:
  // nothing was drawn and the cursor found no sample. setScale recomputes it (and the y range).
  setData(plot, data, reset) {
    const range = reset ? null : this.range || { min: plot.scales.x.min, max: plot.scales.x.max };
    const syncing = this.syncing;
    this.syncing = true;
    try {
      plot.setData(data, !range);
      if (range) plot.setScale("x", range);
    } finally { this.syncing = syncing; }
  }

  // Called from each plot's setScale hook.
  zoomed(src) {
    if (this.syncing) return;
    const { min, max } = src.scales.x;
    this.syncing = true;
    for (const p of this.plots) if (p !== src) p.setScale("x", { min, max });
    this.syncing = false;
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.load(min, max).catch(() => {}), 120);
  }

  reset() {
    clearTimeout(this.timer);
    if (this.abort) this.abort.abort();
    if (this.full) this.apply(this.full, true);
  }

  resize(width) {
    for (const p of this.plots) p.setSize({ width, height: p.height });
  }

  destroy() {
    clearTimeout(this.timer);
    if (this.abort) this.abort.abort();
    for (const p of this.plots) p.destroy();
  }
}
