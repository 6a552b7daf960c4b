// The robot description package form (admins): a .zip / .tar.gz with the URDF and its meshes
// and the import options, posted as multipart with upload progress to
// POST /systems/package (a new system) or /systems/{id}/revisions/package (a new revision).
// A 422 is shown in plain words: its message above the fields, each error beside its field.
import { upload } from "./api.js";
import { h, toast } from "./dom.js";
import { PACKAGE_TYPES, formField, holdText, isPackageName } from "./urdf.js";

const LABELS = {
  file: "Package file", contacts: "Contact links", urdf: "URDF path in the package", base_link: "Base link",
  hold: "Held joints", tool: "Tool link", name: "Name", comment: "Comment",
  warn_alpha_hat: "Warn when min α̂ is below", warn_margin_mm: "or when the margin is below (mm)",
};

/**
 * opts: {path, title, intro, submit ("Import"), withName (bool), prefill {contacts, urdf, base_link,
 * hold, tool, warn_alpha_hat, warn_margin_mm}, onDone(system)}
 */
export function packageForm(opts) {
  const pre = opts.prefill || {};
  const id = (k) => `pkg-${k.replace(/_/g, "-")}`;
  const inputs = {
    file: h("input", { type: "file", id: id("file"), accept: PACKAGE_TYPES.join(","), required: true }),
    contacts: h("input", { id: id("contacts"), required: true, autocomplete: "off", spellcheck: "false", value: (pre.contacts || []).join(", "), placeholder: "wheel_left_link, wheel_right_link, caster_link" }),
    urdf: h("input", { id: id("urdf"), autocomplete: "off", spellcheck: "false", value: pre.urdf || "", placeholder: "the package's only .urdf" }),
    base_link: h("input", { id: id("base_link"), autocomplete: "off", spellcheck: "false", value: pre.base_link || "", placeholder: "the URDF's root link" }),
    hold: h("input", { id: id("hold"), autocomplete: "off", spellcheck: "false", value: holdText(pre.hold), placeholder: "JOINT=VALUE, …" }),
    tool: h("input", { id: id("tool"), autocomplete: "off", spellcheck: "false", value: pre.tool || "", placeholder: "the end of the longest chain" }),
    ...(opts.withName ? { name: h("input", { id: id("name"), maxlength: 200, placeholder: "the URDF's robot name" }) } : {}),
    warn_alpha_hat: h("input", { id: id("warn_alpha_hat"), type: "number", step: "any", value: pre.warn_alpha_hat ?? "" }),
    warn_margin_mm: h("input", { id: id("warn_margin_mm"), type: "number", step: "any", value: pre.warn_margin_mm ?? "" }),
    comment: h("input", { id: id("comment"), maxlength: 2000, placeholder: "where the package comes from, what changed" }),
  };
  const fields = Object.keys(inputs);
  const notes = Object.fromEntries(fields.map((k) => [k, h("div", { class: "field-error", id: `${id(k)}-error`, hidden: true })]));
  const HINTS = {
    file: ".zip, .tar.gz or .tgz with the URDF and its meshes; package:// paths resolve inside it",
    contacts: "required: the links the robot stands on (every wheel and caster), comma-separated; they span the support polygon",
    urdf: "e.g. my_robot_description/urdf/robot.urdf; may be left empty when the package has one .urdf",
    base_link: "the platform frame S_b the wrench is taken in (z up); default: the URDF's root link",
    hold: "joints no trajectory moves, held at a constant value (rad, or m for a prismatic joint): e.g. head_1_joint=0, head_2_joint=0",
    tool: "the link that holds payloads",
  };
  const field = (k) => h("div", { class: "field", "data-field": k }, h("label", { for: id(k) }, LABELS[k], k === "contacts" || k === "file" ? "" : h("span", { class: "muted small" }, " (optional)")),
    inputs[k], HINTS[k] ? h("div", { class: "muted small hint", id: `${id(k)}-hint` }, HINTS[k]) : "", notes[k]);
  for (const k of fields) if (HINTS[k]) inputs[k].setAttribute("aria-describedby", `${id(k)}-hint ${id(k)}-error`);
  const progress = h("progress", { max: 1, value: 0, hidden: true, "aria-label": "upload progress" });
  const status = h("div", { class: "package-result", "aria-live": "polite" });
  const button = h("button", { type: "submit", class: "primary" }, opts.submit || "Import");
  const MORE = ["warn_alpha_hat", "warn_margin_mm", "comment"];
  const more = h("details", { class: "more-options" }, h("summary", {}, "Warning thresholds and comment"),
    h("div", { class: "grid-form" }, ...MORE.map(field)));

  const clear = () => {
    status.replaceChildren();
    for (const k of fields) { notes[k].hidden = true; notes[k].replaceChildren(); inputs[k].removeAttribute("aria-invalid"); }
  };
  const mark = (k, message, hint) => {
    notes[k].hidden = false;
    notes[k].append(h("div", {}, message), hint ? h("div", { class: "hint" }, `How to fix: ${hint}`) : "");
    inputs[k].setAttribute("aria-invalid", "true");
  };
  const showProblem = (err) => {
    const p = err.problem || {};
    const errors = p.errors || [];
    const general = [];
    for (const e of errors) {
      const k = formField(e, fields);
      if (k) mark(k, e.message || p.detail || "not accepted", e.hint);
      else general.push(e);
    }
    const items = general.map((e) => h("li", {}, e.field ? h("strong", {}, `${e.field}: `) : "", e.message || "",
      e.source ? h("span", { class: "muted" }, ` (in ${e.source})`) : "", e.hint ? h("div", { class: "hint" }, `How to fix: ${e.hint}`) : ""));
    const marked = errors.filter((e) => formField(e, fields)).map((e) => LABELS[formField(e, fields)]);
    status.replaceChildren(h("div", { class: "problem", role: "alert" },
      h("p", {}, h("strong", {}, err.status === 422 ? "The package was not imported." : `The import failed (${err.status ? `HTTP ${err.status}` : "no answer"}).`), " ",
        errors.length ? "" : p.detail || err.message,
        marked.length ? `See ${[...new Set(marked)].join(", ")} below.` : ""),
      items.length ? h("ul", {}, items) : ""));
    if (MORE.some((k) => !notes[k].hidden)) more.open = true;
    const first = fields.find((k) => !notes[k].hidden);
    if (first) inputs[first].focus();
  };

  const form = h("form", { class: "card package-import", "aria-label": opts.title, novalidate: true, onsubmit: async (e) => {
    e.preventDefault();
    clear();
    const file = inputs.file.files[0];
    if (!file) { mark("file", "Choose the package file."); inputs.file.focus(); return; }
    if (!isPackageName(file.name)) { mark("file", `${file.name} is not a .zip, .tar.gz or .tgz file.`); inputs.file.focus(); return; }
    if (!inputs.contacts.value.trim()) { mark("contacts", "Name the links the robot stands on."); inputs.contacts.focus(); return; }
    const fd = new FormData();
    fd.append("file", file, file.name);
    for (const k of fields) if (k !== "file" && inputs[k].value.trim() !== "") fd.append(k, inputs[k].value.trim());
    button.disabled = true; button.textContent = "Importing…"; form.setAttribute("aria-busy", "true");
    progress.hidden = false; progress.value = 0;
    status.replaceChildren(h("p", { class: "muted" }, `Uploading ${file.name} (${(file.size / 1048576).toFixed(1)} MiB)…`));
    try {
      const system = await upload(opts.path, fd, (p) => {
        progress.value = p;
        if (p >= 1) status.replaceChildren(h("p", { class: "loading" }, "Uploaded; importing the URDF (unpacking, the tree, the inertials, the support polygon)"));
      });
      toast(opts.doneText ? opts.doneText(system) : `System #${system.id} imported`);
      opts.onDone(system);
    } catch (err) {
      showProblem(err);
    } finally {
      button.disabled = false; button.textContent = opts.submit || "Import"; form.removeAttribute("aria-busy"); progress.hidden = true;
    }
  } },
  h("h2", {}, opts.title), opts.intro ? h("p", { class: "muted small" }, opts.intro) : "",
  h("div", { class: "grid-form" }, ...["file", "contacts", "urdf", "base_link", "hold", "tool", ...(opts.withName ? ["name"] : [])].map(field)),
  more, progress, button, status);
  return form;
}
