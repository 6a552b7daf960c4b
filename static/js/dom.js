// Small DOM and formatting helpers shared by the pages.

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") el.className = v;
    else if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(el.dataset, v);
    else if (v === true) el.setAttribute(k, "");
    else el.setAttribute(k, v);
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export const link = (href, ...children) => h("a", { href, "data-link": true }, ...children);

/**
 * A number for people, to `digits` significant digits (default 3).
 *
 * Rule:
 * - null, undefined, NaN → "–"; ±Infinity → "∞" / "-∞"; a non-number is shown as its string.
 * - 0 (and -0) → "0".
 * - 1e-3 ≤ |x| < 1e6: fixed notation, rounded to `digits` significant digits, except that
 *   the integer part is never rounded away (1020.3 → "1020", 999.96 → "1000"); then zeros
 *   at the end of the fractional part are dropped, never those of the integer part
 *   (100 → "100", 99.96 → "100", 0.0540 → "0.054", 1.50 → "1.5").
 * - |x| < 1e-3 or |x| ≥ 1e6 (also after rounding): scientific, `digits` significant digits in
 *   the mantissa with its trailing zeros dropped, exponent without "+" (1e-7 → "1e-7",
 *   1e6 → "1e6", -2.5e7 → "-2.5e7").
 * - No thousands separators (values copy into files and the CLI as they are); the minus sign
 *   is ASCII "-".
 * @param {unknown} x the value (in whatever unit the caller prints beside it)
 * @param {number} digits significant digits, ≥ 1
 * @returns {string}
 */
export function fmt(x, digits = 3) {
  if (x === null || x === undefined || Number.isNaN(x)) return "–";
  if (typeof x !== "number") return String(x);
  if (x === Infinity) return "∞";
  if (x === -Infinity) return "-∞";
  if (x === 0) return "0";
  const a = Math.abs(x);
  if (a >= 1e-3 && a < 1e6) {
    const decimals = Math.max(0, digits - 1 - Math.floor(Math.log10(a)));
    let s = x.toFixed(Math.min(decimals, 100));
    if (s.includes(".")) s = s.replace(/0+$/, "").replace(/\.$/, "");
    if (Math.abs(Number(s)) < 1e6) return s === "-0" ? "0" : s;
  }
  const [mant, exp] = x.toExponential(Math.max(0, digits - 1)).split("e");
  const m = mant.includes(".") ? mant.replace(/0+$/, "").replace(/\.$/, "") : mant;
  return `${m}e${exp.replace("+", "")}`;
}

export const fmtSigned = (x, d = 3) => (x > 0 ? "+" : "") + fmt(x, d);

// the engine's lower-case clause ("no payload is safe: ...") as a sentence: capital, full stop
export function sentence(text) {
  const s = String(text).trim();
  return s ? `${s[0].toUpperCase()}${s.slice(1)}${/[.!?]$/.test(s) ? "" : "."}` : "";
}

export function fmtTime(iso) {
  if (!iso) return "–";
  const d = new Date(iso);
  return d.toLocaleString(undefined, { dateStyle: "medium", timeStyle: "short" });
}

export function badge(text, kind) {
  return h("span", { class: `badge badge-${kind || text}` }, text.replace("_", " "));
}

export function verdictBadge(a) {
  if (a.status !== "done") return badge(a.status, a.status);
  return badge(a.verdict, a.verdict);
}

export function toast(message, kind = "info") {
  const el = h("div", { class: `toast toast-${kind}`, role: kind === "error" ? "alert" : "status" }, message);
  document.getElementById("toasts").append(el);
  setTimeout(() => el.remove(), kind === "error" ? 8000 : 4000);
}

// A problem+json error rendered for people: the detail, then each located error.
export function problemView(err) {
  const p = err.problem || {};
  const items = (p.errors || []).map((e) => {
    const where = [
      e.source && `${e.source}`,
      e.row !== undefined && `row ${e.row}`,
      e.column !== undefined && `column ${e.column}`,
      e.field && `field ${e.field}`,
    ].filter(Boolean).join(", ");
    return h("li", {}, where ? h("strong", {}, where + ": ") : "", e.message || "", e.hint ? h("div", { class: "hint" }, "How to fix: " + e.hint) : "");
  });
  return h("div", { class: "problem", role: "alert" },
    h("p", {}, h("strong", {}, p.title || "Error"), " — ", p.detail || err.message),
    items.length ? h("ul", {}, items) : "");
}

export function empty(message, ...extra) {
  return h("div", { class: "empty" }, h("p", {}, message), ...extra);
}

// Direction of an edge's midpoint in the platform frame S_b (x forward, y left).
export function edgeDirection(polygon, i) {
  const a = polygon[i - 1], b = polygon[i % polygon.length];
  if (!a || !b) return "";
  const ang = (Math.atan2((a[1] + b[1]) / 2, (a[0] + b[0]) / 2) * 180) / Math.PI;
  const names = ["front", "front-left", "left", "rear-left", "rear", "rear-right", "right", "front-right"];
  return names[((Math.round(ang / 45) % 8) + 8) % 8];
}
