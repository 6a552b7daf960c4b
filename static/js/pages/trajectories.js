// Trajectories: upload (drag and drop or file picker, with progress and the engine's
// validation errors shown against the offending line), and the list (search, sort, pages).
import { api, upload } from "../api.js";
import { empty, fmt, fmtTime, h, link, problemView, toast } from "../dom.js";
import { listLoader, listState, listTable, searchBox } from "../revisions.js";
import { offendingLine } from "../source.js";

const PAGE = 50;
const COLUMNS = [["#", "id"], ["Name", "name"], ["Samples", "n_samples", "num"], ["Duration (s)", "duration_s", "num"],
  ["Joints", "n_joints", "num"], ["Derived", null], ["Uploaded", "created_at"]];

export async function render(root, _params, ctx) {
  const canRun = ["editor", "admin"].includes(ctx.user.role);
  const systems = (await api("/systems?limit=500")).items;
  const { state, save } = listState(["q", "sort"], PAGE);
  root.append(h("div", { class: "page-head" }, h("h1", {}, "Trajectories")));
  if (canRun) root.append(uploadCard(systems, ctx));
  const list = h("div", { class: "list-body" }, h("p", { class: "loading" }, "Loading…"));
  const search = searchBox("search", "Search by name", state.q, (v) => { state.q = v; state.offset = 0; load(false); });
  root.append(h("section", { class: "card", "aria-label": "trajectories" },
    h("div", { class: "list-head" }, h("h2", {}, "Uploaded"), h("form", { role: "search", onsubmit: (e) => e.preventDefault() }, search)), list));
  const { load, cancel } = listLoader("/trajectories", state, save, (page) => {
    if (!page.items.length) {
      list.replaceChildren(state.q ? empty(`No trajectory has “${state.q}” in its name.`)
        : empty("No trajectory uploaded yet.", h("p", { class: "muted" }, "CSV with t, q1…qn (rad, s; optional qd, qdd) or ROS 2 / MoveIt JSON.")));
      return;
    }
    list.replaceChildren(...listTable(page, { name: "trajectories", what: "trajectories", columns: COLUMNS, state, reload: load,
      row: (t) => h("tr", { "data-id": t.id },
        h("td", {}, link(`/trajectories/${t.id}`, `#${t.id}`)),
        h("td", { class: "name" }, link(`/trajectories/${t.id}`, t.name)),
        h("td", { class: "num" }, t.n_samples.toLocaleString()),
        h("td", { class: "num" }, fmt(t.duration_s, 4)),
        h("td", { class: "num" }, t.n_joints),
        h("td", {}, (t.derived || []).join(", ") || "–"),
        h("td", {}, fmtTime(t.created_at))) }));
  });
  await load(false);
  return cancel;
}

function uploadCard(systems, ctx) {
  const input = h("input", { type: "file", id: "file", accept: ".csv,.json,text/csv,application/json", class: "visually-hidden" });
  const chosen = h("span", { class: "muted" }, "no file chosen");
  const zone = h("label", { for: "file", class: "dropzone", tabindex: "0" },
    h("strong", {}, "Drop a trajectory file here"), h("span", {}, " or press to choose one"),
    h("div", { class: "muted small" }, "CSV: t, q1…q6 (s, rad), optional qd1…, qdd1…; JSON: ROS 2 JointTrajectory or MoveIt RobotTrajectory"));
  const system = h("select", { id: "system" }, systems.map((s) => h("option", { value: s.id }, `${s.name} (rev ${s.latest.revision})`)));
  const analyse = h("input", { type: "checkbox", id: "analyse", checked: true });
  const progress = h("progress", { max: 1, value: 0, hidden: true, "aria-label": "upload progress" });
  const result = h("div", { class: "upload-result", "aria-live": "polite" });
  let file = null;
  const choose = (f) => { file = f; chosen.textContent = f ? `${f.name} (${(f.size / 1024).toFixed(0)} KiB)` : "no file chosen"; result.replaceChildren(); };
  input.addEventListener("change", () => choose(input.files[0] || null));
  zone.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); input.click(); } });
  for (const ev of ["dragenter", "dragover"]) zone.addEventListener(ev, (e) => { e.preventDefault(); zone.classList.add("over"); });
  for (const ev of ["dragleave", "drop"]) zone.addEventListener(ev, () => zone.classList.remove("over"));
  zone.addEventListener("drop", (e) => { e.preventDefault(); if (e.dataTransfer.files[0]) choose(e.dataTransfer.files[0]); });

  const button = h("button", { type: "submit", class: "primary" }, "Upload");
  const form = h("form", { class: "card upload", "aria-label": "upload a trajectory", onsubmit: async (e) => {
    e.preventDefault();
    if (!file) { result.replaceChildren(h("p", { class: "form-error" }, "Choose a file first.")); return; }
    const fd = new FormData();
    fd.append("file", file, file.name);
    button.disabled = true; progress.hidden = false; progress.value = 0;
    result.replaceChildren(h("p", { class: "muted" }, `Uploading ${file.name}…`));
    try {
      const t = await upload(`/trajectories?system_id=${system.value}&name=${encodeURIComponent(file.name)}`, fd, (p) => { progress.value = p; });
      progress.value = 1;
      if (analyse.checked) {
        result.replaceChildren(h("p", {}, `Stored as trajectory #${t.id} (${t.n_samples.toLocaleString()} samples); starting the analysis…`));
        const a = await api("/analyses", { method: "POST", body: { trajectory_id: t.id, system_id: Number(system.value) } });
        toast(`Trajectory #${t.id} uploaded; analysis #${a.id} started`);
        ctx.navigate(`/analyses/${a.id}`);
      } else {
        toast(`Trajectory #${t.id} uploaded`);
        ctx.navigate(`/trajectories/${t.id}`);
      }
    } catch (err) {
      result.replaceChildren(problemView(err), await offendingLine([file], err));
    } finally {
      button.disabled = false; progress.hidden = true;
    }
  } },
    h("h2", {}, "Upload a trajectory"), zone, input, h("p", {}, "File: ", chosen),
    h("div", { class: "row" }, h("label", { for: "system" }, "System "), system,
      h("label", { class: "check" }, analyse, " analyse right after the upload")),
    progress, button, result);
  return form;
}
