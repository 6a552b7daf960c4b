// One parameter set: its revisions shown as tables with named columns and units (standard:
// a row per link; wrench / thesis: a row per named parameter), the raw JSON one click away,
// and a new revision that can re-analyse trajectories picked from the list.
import { api } from "../api.js";
import { empty, fmt, h, link, toast } from "../dom.js";
import { revisionsView } from "../revisions.js";

export async function render(root, [idText], ctx) {
  const id = Number(idText);
  const draw = async (saved) => {
    const p = await api(`/parameter-sets/${id}`);
    const kind = {
      base: "/parameter-sets",
      fetchRevision: (n) => api(`/parameter-sets/${id}/revisions/${n}`),
      docView: (rev) => parameterView(rev.document || {}),
      extraFields: () => [trajectoryPicker()],
      bodyFor: (doc, comment, extra) => ({
        document: doc, comment: comment || null,
        reanalyze_trajectory_ids: extra[0].selected(),
      }),
    };
    const started = saved?.reanalysis_ids?.length ? h("div", { class: "card notice", role: "status" },
      `Revision ${saved.latest.revision} saved; analyses started: `,
      saved.reanalysis_ids.flatMap((aid, i) => [i ? ", " : "", link(`/analyses/${aid}`, `#${aid}`)])) : "";
    root.replaceChildren(h("div", { class: "page-head" }, h("div", {}, h("p", { class: "crumbs" }, link("/parameter-sets", "Parameter sets"), " / ", `#${id}`), h("h1", {}, p.name)),
      h("span", { class: "muted" }, `${p.latest.form} form, for `, link(`/systems/${p.system_id}`, `system #${p.system_id}`))),
      started, ...revisionsView(p, kind, ctx, async (res) => { await draw(res); toast("Revision saved"); }));
  };
  await draw();
}

const num = (x, d = 5) => h("td", { class: "num" }, fmt(x, d));
const table = (cls, head, rows) => h("div", { class: "table-wrap" }, h("table", { class: `list ${cls}` },
  h("thead", {}, h("tr", {}, head.map((t) => h("th", { scope: "col" }, t)))), h("tbody", {}, rows)));

// The unit of a named parameter: J… kg·m², ms… kg·m, m… kg (thesis Tables 3.3 and 3.4).
export function unitOf(name) {
  if (/^J/.test(name)) return "kg·m²";
  if (/^ms/.test(name)) return "kg·m";
  if (/^m/.test(name)) return "kg";
  return "";
}

function parameterView(doc) {
  const parts = [];
  if (doc.label || doc.provenance) {
    parts.push(h("dl", { class: "kv" }, doc.label ? [h("dt", {}, "label"), h("dd", {}, doc.label)] : "",
      ...Object.entries(doc.provenance || {}).map(([k, v]) => [h("dt", {}, k.replaceAll("_", " ")), h("dd", {}, typeof v === "object" ? JSON.stringify(v) : String(v))])));
  }
  if (Array.isArray(doc.links)) {
    const rows = doc.links.map((l, i) => {
      const [Jxx, Jxy, Jxz, Jyy, Jyz, Jzz, msx, msy, msz, m] = l;
      const com = (ms) => (m ? ms / m : null);
      return h("tr", {}, h("td", {}, String(i + 1)), num(m, 4), num(com(msx), 4), num(com(msy), 4), num(com(msz), 4),
        num(Jxx), num(Jxy), num(Jxz), num(Jyy), num(Jyz), num(Jzz));
    });
    const total = doc.links.reduce((s, l) => s + (l[9] || 0), 0);
    parts.push(h("h4", {}, "Links (standard parameters; COM = ms / m in the link frame, J about the link frame origin)"),
      table("links", ["link", "m (kg)", "COM x (m)", "COM y (m)", "COM z (m)", "Jxx (kg·m²)", "Jxy (kg·m²)", "Jxz (kg·m²)", "Jyy (kg·m²)", "Jyz (kg·m²)", "Jzz (kg·m²)"], rows),
      h("p", { class: "muted small" }, `total arm mass ${fmt(total, 5)} kg`));
  }
  for (const [key, title] of [["values", "Base-wrench parameters (thesis Table 3.4)"], ["base", "Identified base parameters (thesis Table 3.3)"], ["ext", "Extra identified parameters"]]) {
    if (doc[key] && typeof doc[key] === "object") {
      parts.push(h("h4", {}, title), table("named", ["parameter", "value", "unit"],
        Object.entries(doc[key]).map(([n, v]) => h("tr", {}, h("td", {}, h("code", {}, n)), num(v), h("td", {}, unitOf(n) || "–")))));
    }
  }
  return h("div", { class: "doc-tables parameter-tables" }, ...(parts.length ? parts : [empty("No table view for this document; see the raw JSON.")]));
}

// Trajectories to analyse again with the new revision: a searchable checkbox list.
function trajectoryPicker() {
  const chosen = new Set();
  const list = h("div", { class: "pick-list", role: "group", "aria-label": "trajectories to analyse again" }, h("p", { class: "loading" }, "Loading trajectories…"));
  const count = h("span", { class: "muted small", "aria-live": "polite" }, "none chosen");
  const shown = [];
  const update = () => { count.textContent = chosen.size ? `${chosen.size} chosen` : "none chosen"; };
  let seq = 0;
  const load = async (q) => {
    const mine = ++seq;
    const page = await api(`/trajectories?limit=100${q ? `&q=${encodeURIComponent(q)}` : ""}`);
    if (mine !== seq) return;
    shown.length = 0;
    list.replaceChildren(...(page.items.length ? page.items.map((t) => {
      shown.push(t.id);
      const box = h("input", { type: "checkbox", value: t.id, checked: chosen.has(t.id), "data-id": t.id,
        onchange: () => { if (box.checked) chosen.add(t.id); else chosen.delete(t.id); update(); } });
      return h("label", { class: "check pick" }, box, ` #${t.id} ${t.name} `, h("span", { class: "muted small" }, `${t.n_samples.toLocaleString()} samples, ${fmt(t.duration_s, 4)} s`));
    }) : [h("p", { class: "muted" }, "No trajectory matches.")]),
    ...(page.total > page.items.length ? [h("p", { class: "muted small" }, `${page.items.length} of ${page.total} shown; search to narrow.`)] : []));
  };
  let timer = null;
  const search = h("input", { type: "search", id: "pick-search", placeholder: "search trajectories by name", "aria-label": "search trajectories by name",
    oninput: () => { clearTimeout(timer); timer = setTimeout(() => load(search.value.trim()), 250); } });
  const all = h("button", { type: "button", onclick: () => {
    for (const box of list.querySelectorAll("input[type=checkbox]")) { box.checked = true; chosen.add(Number(box.value)); }
    update();
  } }, "choose all shown");
  const none = h("button", { type: "button", onclick: () => {
    chosen.clear(); for (const box of list.querySelectorAll("input[type=checkbox]")) box.checked = false; update();
  } }, "clear");
  load("");
  return {
    el: h("fieldset", { class: "reanalyze" }, h("legend", {}, "Analyse these trajectories again with the new revision"),
      h("div", { class: "row" }, search, all, none, count), list),
    selected: () => [...chosen],
  };
}
