// The review record of one analysis: a printable page (print to PDF from the browser) with the
// verdict, the α̂(t) and margin plots (each exportable as PNG), the exact inputs with their
// SHA-256, the system and parameter revisions, and the review history. Everything from the API.
import { api } from "../api.js";
import { badge, edgeDirection, fmt, fmtTime, h, link, verdictBadge } from "../dom.js";
import { exportPng } from "../export.js";
import { headlineSentence, summaryRows } from "../headline.js";
import { edgeColor } from "../names.js";
import { fetchWindow, hLines, shadeSegments } from "../plot.js";

const PRINT_WIDTH = 680; // px: the plots fit an A4 page (180 mm between the margins) as drawn

export async function render(root, [idText], ctx) {
  const id = Number(idText);
  const a = await api(`/analyses/${id}`);
  const [traj, sysrev, psrev, reviews] = await Promise.all([
    api(`/trajectories/${a.trajectory_id}`),
    api(`/system-revisions/${a.system_revision_id}`),
    api(`/parameter-set-revisions/${a.parameter_set_revision_id}`),
    api(`/reviews?analysis_id=${id}&limit=500`),
  ]);
  const polygon = sysrev.document.platform.support_polygon;
  const edgeName = (e) => `e${e}${edgeDirection(polygon, e) ? ` (${edgeDirection(polygon, e)})` : ""}`;
  const s = a.summary;
  const printBtn = h("button", { type: "button", class: "primary", id: "report-print" }, "Print / save as PDF");
  printBtn.addEventListener("click", () => window.print());
  const tools = h("div", { class: "record-tools no-print" },
    h("p", { class: "crumbs" }, link("/analyses", "Analyses"), " / ", link(`/analyses/${id}`, `#${id}`), " / review record"),
    h("div", { class: "row" }, link(`/analyses/${id}`, "← Back to the analysis"), printBtn));
  const record = h("article", { class: "record", "aria-label": `review record of analysis ${id}` });
  root.append(tools, record);

  record.append(h("header", { class: "record-head" },
    h("p", { class: "record-kind" }, "Tipover Review — review record"),
    h("h1", {}, `Analysis #${a.id}: ${traj.name} `, verdictBadge(a), a.flagged ? badge("flagged", "flagged") : "",
      a.review_state !== "none" ? badge(a.review_state) : ""),
    h("p", { class: "muted small" }, `${s?.system || `system ${sysrev.system_id}`}, revision ${sysrev.revision} · parameters ${s?.parameters || `set ${psrev.parameter_set_id}`}, revision ${psrev.revision} · submitted ${fmtTime(a.created_at)}${a.finished_at ? ` · computed ${fmtTime(a.finished_at)}` : ""}`)));

  if (a.status !== "done") {
    record.append(h("section", { class: "record-section" }, h("h2", {}, "Verdict"),
      h("p", { class: "sentence" }, a.status === "failed" ? `The analysis failed: ${a.error?.message || "no message"}` : `The analysis is ${a.status}; the record is complete once it is done.`)));
  } else {
    record.append(verdictSection(a, s, sysrev, edgeName));
  }

  const plots = h("section", { class: "record-section record-plots", "aria-label": "plots" });
  if (a.status === "done") record.append(plots);
  record.append(inputsSection(a, traj, sysrev, psrev), historySection(reviews), h("footer", { class: "record-foot muted small" },
    `Record generated ${fmtTime(new Date().toISOString())} by ${ctx.user.username} from ${location.origin}/api/v1/analyses/${id}. `,
    "Stored records are never changed in place: the inputs above, identified by their SHA-256, reproduce this analysis."));

  const made = [];
  if (a.status === "done") made.push(...(await drawPlots(plots, a, s, sysrev, polygon, edgeName)));
  root.dataset.ready = "1";
  return () => { for (const u of made) u.destroy(); };
}

function nominalText(s) {
  const used = s.nominal_used || (typeof s.nominal === "number" ? "value" : s.nominal);
  const words = { first: "α at the first sample", max: "α of the most stable sample", max_abs: "max |α| (every sample tips)", value: "the given value" }[used] || String(s.nominal);
  return `${fmt(s.alpha_nom, 4)} = ${words}${s.nominal_note ? ` (${s.nominal_note})` : ""}`;
}

function verdictSection(a, s, sysrev, edgeName) {
  const kv = (k, v) => [h("dt", {}, k), h("dd", {}, v)];
  const notes = [...(s.assumptions || []).map((x) => ["assumed", x]), ...(s.warnings || []).map((x) => ["warning", x])];
  const threshold = sysrev.warn_alpha_hat !== null ? `α̂ < ${fmt(sysrev.warn_alpha_hat)}` : sysrev.warn_margin_mm !== null ? `margin < ${fmt(sysrev.warn_margin_mm)} mm` : "none set";
  return h("section", { class: `record-section record-verdict verdict-${s.verdict}`, "aria-label": "verdict" },
    h("h2", {}, "Verdict"),
    h("p", { class: "sentence" }, headlineSentence(s, edgeName)),
    h("dl", { class: "kv" },
      kv("verdict", `${s.verdict}${a.flagged ? " — flagged for review" : ""}`),
      kv("min α̂", `${fmt(s.min_alpha_hat, 4)} at ${fmt(s.t_min_alpha_hat, 4)} s (${edgeName(s.critical_edge_at_min)})`),
      kv("min margin", `${fmt(s.min_margin_mm, 4)} mm at ${fmt(s.t_min_margin_mm, 4)} s (α-critical edge)`),
      ...summaryRows(s, edgeName, kv),
      kv("unstable intervals", (s.unstable_intervals || []).length ? s.unstable_intervals.map((i) => `${fmt(i.t_start, 4)}–${fmt(i.t_end, 4)} s (${i.edges.map((e) => `e${e}`).join(" → ")})`).join("; ") : "none"),
      kv("warning threshold", threshold),
      kv("motion", `${fmt(s.duration_s, 4)} s, ${s.samples.toLocaleString()} samples`),
      kv("α_nom", nominalText(s)),
      kv("total mass", `${fmt(s.total_mass_kg, 4)} kg (without payload)`),
      kv("computed in", `${fmt(a.compute_s * 1000, 3)} ms`)),
    s.uncertainty ? h("p", { class: "small" }, h("strong", {}, "Parameter uncertainty: "),
      `lowest α̂ − ${fmt(s.uncertainty.z, 3)}σ = ${fmt(s.uncertainty.min_alpha_hat_lo, 3)}. `, h("span", { class: "muted" }, s.uncertainty.approximation || "")) : "",
    notes.length ? h("ul", { class: "notes small" }, notes.map(([k, x]) => h("li", {}, badge(k, k), " ", x))) : "");
}

function inputsSection(a, traj, sysrev, psrev) {
  const hash = (x) => h("code", { class: "sha" }, x);
  const s = a.summary;
  const mismatch = s && s.trajectory_sha256 && s.trajectory_sha256 !== traj.sha256;
  const row = (what, name, ident, sha) => h("tr", {}, h("th", { scope: "row" }, what),
    h("td", {}, h("div", {}, name, h("span", { class: "muted" }, ` · ${ident}`)), sha ? h("div", { class: "sha-line" }, h("span", { class: "muted small" }, "SHA-256 "), hash(sha)) : ""));
  return h("section", { class: "record-section", "aria-label": "inputs" }, h("h2", {}, "Inputs"),
    h("div", { class: "table-wrap" }, h("table", { class: "list inputs" },
      h("thead", {}, h("tr", {}, h("th", {}, "input"), h("th", {}, "what, and its SHA-256"))),
      h("tbody", {},
        row("trajectory (bytes as uploaded)", `${traj.name} — ${traj.n_samples.toLocaleString()} samples, ${fmt(traj.duration_s, 4)} s${traj.derived.length ? `, derived ${traj.derived.join(", ")}` : ""}`, `trajectory ${traj.id}`, traj.sha256),
        row("system revision", `${s?.system || ""} — revision ${sysrev.revision}${sysrev.comment ? `: ${sysrev.comment}` : ""}`, `system ${sysrev.system_id}, revision id ${sysrev.id}`, sysrev.sha256),
        row("parameter set revision", `${s?.parameters || ""} — revision ${psrev.revision} (${psrev.form} form)${psrev.label ? `: ${psrev.label}` : ""}`, `set ${psrev.parameter_set_id}, revision id ${psrev.id}`, psrev.sha256),
        row("options", Object.entries(a.options || {}).map(([k, v]) => `${k} = ${JSON.stringify(v)}`).join(", ") || "defaults", `analysis ${a.id}`, "")))),
    mismatch ? h("p", { class: "problem", role: "alert" }, `The analysis recorded trajectory SHA-256 ${s.trajectory_sha256}, which differs from the stored trajectory's.`) : "",
    psrev.warnings?.length ? h("p", { class: "small" }, "Parameter warnings: ", psrev.warnings.join("; ")) : "");
}

function historySection(reviews) {
  const items = [...reviews.items].sort((x, y) => String(x.created_at).localeCompare(String(y.created_at)));
  return h("section", { class: "record-section", "aria-label": "review history" }, h("h2", {}, "Review history"),
    items.length ? h("table", { class: "list history" },
      h("thead", {}, h("tr", {}, h("th", {}, "when"), h("th", {}, "who"), h("th", {}, "decision"), h("th", {}, "comment"))),
      h("tbody", {}, items.map((r) => h("tr", {}, h("td", {}, fmtTime(r.created_at)), h("td", {}, r.username || `user ${r.user_id}`),
        h("td", {}, badge(r.decision)), h("td", { class: "comment" }, r.comment || "–")))))
      : h("p", { class: "muted history" }, "No review yet."));
}

async function drawPlots(section, a, s, sysrev, polygon, edgeName) {
  const n = polygon.length;
  const mCols = Array.from({ length: n }, (_, i) => `M_${i + 1}`);
  const w = await fetchWindow(a.id, ["alpha_hat", ...mCols], null, null);
  const c = w.columns;
  const W = (s.total_mass_kg || 0) * (sysrev.document.gravity ?? 9.81); // N: margin (mm) = M_i / W
  const alphaEl = h("div", { class: "plot", id: "report-alpha" });
  const marginEl = h("div", { class: "plot", id: "report-margins" });
  const pngBtn = (idAttr) => h("button", { type: "button", class: "small no-print", id: idAttr }, "PNG");
  const alphaBtn = pngBtn("report-alpha-png"), marginBtn = pngBtn("report-margins-png");
  const alphaTitle = `Analysis #${a.id}: moment-height stability α̂(t)`;
  const marginTitle = `Analysis #${a.id}: margin per edge M_i / (m g) (mm)`;
  section.append(
    h("figure", { class: "record-figure" }, h("div", { class: "plot-head" }, h("h2", {}, "Moment-height stability α̂(t)"), alphaBtn), alphaEl,
      h("figcaption", { class: "muted small" }, "Shaded: unstable (α̂ < 0), coloured by critical edge; red line α̂ = 0 (tips over)",
        sysrev.warn_alpha_hat !== null ? `, amber dashed: the warning threshold ${fmt(sysrev.warn_alpha_hat)}` : "",
        w.decimated ? `. ${w.n_total.toLocaleString()} samples shown as min/max of ${c.t.length / 2} buckets (no extreme hidden).` : ".")),
    h("figure", { class: "record-figure" }, h("div", { class: "plot-head" }, h("h2", {}, "Margin per edge (mm)"), marginBtn), marginEl,
      h("figcaption", { class: "muted small" }, "The edge moment M_i over the weight m g: how far the system's effective centre of mass lies inside edge i",
        sysrev.warn_margin_mm !== null ? `; amber dashed: the warning threshold ${fmt(sysrev.warn_margin_mm)} mm.` : ".")));
  const width = Math.max(260, Math.min(PRINT_WIDTH, section.clientWidth - 2));
  const common = { width, scales: { x: { time: false } }, cursor: { drag: { x: false, y: false } }, legend: { live: false } };
  const alpha = new uPlot({
    ...common, height: 240,
    axes: [{ label: "t (s)" }, { label: "α̂ (1 = nominal)" }],
    series: [{ label: "t (s)" }, { label: "α̂", stroke: "#111", width: 1.5 }],
    hooks: {
      drawClear: [shadeSegments(() => w.segments)],
      draw: [hLines(() => [{ y: 0, color: "#b91c1c", label: "α̂ = 0: tips over" },
        { y: sysrev.warn_alpha_hat, color: "#d97706", dash: [6, 4], label: `warning ${fmt(sysrev.warn_alpha_hat)}` }])],
    },
  }, [c.t, c.alpha_hat], alphaEl);
  const margins = new uPlot({
    ...common, height: 220,
    axes: [{ label: "t (s)" }, { label: "margin (mm)" }],
    series: [{ label: "t (s)" }, ...mCols.map((k, i) => ({ label: edgeName(i + 1), stroke: edgeColor(i + 1), width: 1.25 }))],
    hooks: { draw: [hLines(() => [{ y: 0, color: "#b91c1c" }, { y: sysrev.warn_margin_mm, color: "#d97706", dash: [6, 4], label: `warning ${fmt(sysrev.warn_margin_mm)} mm` }])] },
  }, [c.t, ...mCols.map((k) => c[k].map((v) => (v === null || !W ? null : (v / W) * 1000)))], marginEl);
  alphaBtn.addEventListener("click", () => exportPng(alpha, `analysis${a.id}_alpha_hat.png`, alphaTitle));
  marginBtn.addEventListener("click", () => exportPng(margins, `analysis${a.id}_margins.png`, marginTitle));
  return [alpha, margins];
}
