// Identification: wrench parameters from force-torque logs (thesis ch. 4).  The form uploads
// an offset recording and the logs with progress; the engine's validation errors are shown
// against the offending line.  Below it, the past runs.
import { api, upload } from "../api.js";
import { empty, fmt, fmtTime, h, link, problemView, toast } from "../dom.js";
import { offendingLine } from "../source.js";

const PAGE = 50;

export async function render(root, _params, ctx) {
  const admin = ctx.user.role === "admin";
  root.append(h("div", { class: "page-head" }, h("div", {}, h("h1", {}, "Identification"),
    h("p", { class: "muted small" }, "Wrench parameters from a 6-axis force-torque sensor under the arm (thesis ch. 4). The result is a new revision of a parameter set, with σ, covariance and provenance."))));
  if (admin) root.append(await formCard(ctx));
  const list = h("div", { class: "table-wrap" }, h("p", { class: "loading" }, "Loading…"));
  root.append(h("section", { class: "card", "aria-label": "identification runs" }, h("h2", {}, "Runs"), list));
  let offset = 0;
  async function load() {
    const page = await api(`/identifications?limit=${PAGE}&offset=${offset}`);
    if (!page.items.length) {
      list.replaceChildren(empty("No identification run yet.", admin ? "" : h("p", { class: "muted" }, "An admin runs identifications.")));
      return;
    }
    list.replaceChildren(h("table", { class: "list runs" },
      h("thead", {}, h("tr", {}, ["#", "Logs", "Model", "Parameter set", "Condition number", "Warnings", "Compute (s)", "Run"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", {}, page.items.map((r) => h("tr", {},
        h("td", {}, link(`/identification/${r.id}`, `#${r.id}`)),
        h("td", {}, link(`/identification/${r.id}`, r.logs.filter((l) => l.role !== "offset").map((l) => l.name).join(", "))),
        h("td", {}, r.summary.model),
        h("td", {}, link(`/parameter-sets/${r.parameter_set_id}`, `#${r.parameter_set_id}`), ` rev ${r.revision}`),
        h("td", { class: "num" }, fmt(r.summary.condition_number, 4)),
        h("td", { class: "num" }, r.summary.warnings.length),
        h("td", { class: "num" }, fmt(r.compute_s, 2)),
        h("td", {}, fmtTime(r.created_at)))))),
    page.total > PAGE ? h("div", { class: "pager" },
      h("button", { type: "button", disabled: offset === 0, onclick: () => { offset -= PAGE; load(); } }, "← Newer"),
      h("span", {}, `${offset + 1}–${Math.min(offset + PAGE, page.total)} of ${page.total}`),
      h("button", { type: "button", disabled: offset + PAGE >= page.total, onclick: () => { offset += PAGE; load(); } }, "Older →")) : "");
  }
  await load();
}

async function formCard(ctx) {
  const sets = (await api("/parameter-sets?limit=500")).items;
  const field = (id, label, input, hint) => h("div", { class: "field" }, h("label", { for: id }, label), input, hint ? h("div", { class: "muted small" }, hint) : "");
  const offsetIn = h("input", { type: "file", id: "offset", accept: ".csv,text/csv", required: true });
  const logsIn = h("input", { type: "file", id: "logs", accept: ".csv,text/csv", multiple: true, required: true });
  const target = h("select", { id: "parameter-set" }, sets.map((p, i) => h("option", { value: p.id, selected: i === sets.length - 1 }, `#${p.id} ${p.name} (rev ${p.latest.revision}, system #${p.system_id})`)));
  const model = h("select", { id: "model" }, [["auto", "auto: ext for a Table 3.4 arm"], ["ext", "ext: κᵉˣᵗ on the known set"], ["full", "full: every wrench parameter"]].map(([v, t]) => h("option", { value: v }, t)));
  const period = h("input", { type: "number", id: "period", min: "0", step: "any", placeholder: "not periodic" });
  const cutoff = h("input", { type: "number", id: "cutoff", min: "0", step: "any", placeholder: "fs / 40" });
  const physical = h("input", { type: "checkbox", id: "physical" });
  const comment = h("textarea", { id: "comment", rows: 2, maxlength: 2000, placeholder: "e.g. new gripper cabling" });
  const reanalyze = h("input", { id: "reanalyze", placeholder: "e.g. 1, 2, 5" });
  const progress = h("progress", { max: 1, value: 0, hidden: true, "aria-label": "upload progress" });
  const result = h("div", { class: "upload-result", "aria-live": "polite" });
  const button = h("button", { type: "submit", class: "primary" }, "Identify");

  const form = h("form", { class: "card identify", "aria-label": "run an identification", onsubmit: async (e) => {
    e.preventDefault();
    const logs = [...logsIn.files];
    if (!offsetIn.files[0] || !logs.length) { result.replaceChildren(h("p", { class: "form-error" }, "Choose the offset recording and at least one log.")); return; }
    const fd = new FormData();
    fd.append("offset", offsetIn.files[0], offsetIn.files[0].name);
    for (const f of logs) fd.append("logs", f, f.name);
    fd.append("parameter_set_id", target.value);
    fd.append("model", model.value);
    fd.append("period_s", period.value);
    fd.append("cutoff_hz", cutoff.value);
    fd.append("physical", physical.checked ? "true" : "false");
    fd.append("comment", comment.value);
    fd.append("reanalyze_trajectory_ids", reanalyze.value);
    button.disabled = true; progress.hidden = false; progress.value = 0;
    result.replaceChildren(h("p", { class: "muted" }, `Uploading ${logs.length + 1} files…`));
    try {
      const run = await upload("/identifications", fd, (p) => {
        progress.value = p;
        if (p >= 1) result.replaceChildren(h("p", { class: "loading" }, "Identifying"));
      });
      toast(`Identification #${run.id}: parameter set #${run.parameter_set_id} revision ${run.revision}`);
      ctx.navigate(`/identification/${run.id}`);
    } catch (err) {
      result.replaceChildren(problemView(err), await offendingLine([offsetIn.files[0], ...logs], err));
    } finally {
      button.disabled = false; progress.hidden = true;
    }
  } },
  h("h2", {}, "Run an identification"),
  h("div", { class: "grid-form" },
    field("offset", "Offset recording (sensor unloaded)", offsetIn, "CSV t, fx, fy, fz, mx, my, mz (s, N, N·m), raw readings in S_s"),
    field("logs", "Experiment logs", logsIn, "CSV t, q1…qn, fx…mz (s, rad, N, N·m); the first identifies, the others cross-validate"),
    field("parameter-set", "Add the result as a revision of", target, "its latest revision is the prior (the known κ for ext); analyses of this set use the new revision from then on"),
    field("model", "Model", model),
    field("period", "Excitation period (s)", period, "the first log's Fourier period: averaged over periods, noise estimated"),
    field("cutoff", "Low-pass cut-off (Hz)", cutoff),
    field("comment", "Revision comment", comment),
    field("reanalyze", "Analyse these trajectory ids again with the new revision", reanalyze)),
  h("div", { class: "row" }, h("label", { class: "check" }, physical, " physically consistent fit (masses and diagonal inertias ≥ 0)")),
  progress, button, result);
  return form;
}
