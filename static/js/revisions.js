// Revisioned records (systems, parameter sets): list revisions, view one, diff two, add one;
// and the pieces the list pages share (state in the URL query, loading, search, sortable
// headers, pager).
import { api } from "./api.js";
import { diff } from "./docdiff.js";
import { fmtTime, h, problemView, toast } from "./dom.js";

// A list's state (q, sort, offset, limit and the page's filters) read from and written to the
// URL query, so reload and back/forward show the same rows (`?limit=` picks the page size,
// 1–500). `save(true)` for a deliberate step (a sort, a page), `save(false)` while typing.
export function listState(keys, pageSize = 50) {
  const q = new URLSearchParams(location.search);
  const state = Object.fromEntries(keys.map((k) => [k, q.get(k) || ""]));
  state.offset = Math.max(0, Math.floor(Number(q.get("offset"))) || 0);
  state.limit = Math.min(500, Math.max(1, Math.floor(Number(q.get("limit"))) || pageSize));
  const save = (push) => {
    const p = new URLSearchParams(Object.entries(state).filter(([k, v]) =>
      v !== "" && !(k === "offset" && v === 0) && !(k === "limit" && v === pageSize)));
    const url = location.pathname + (p.toString() ? `?${p}` : "");
    if (url === location.pathname + location.search) return;
    if (push) history.pushState(null, "", url); else history.replaceState(null, "", url);
  };
  return { state, save };
}

// The API query of a list: limit, offset, q, sort and the filters that are set.
export function listQuery(state, extra = {}) {
  const p = new URLSearchParams(extra);
  for (const [k, v] of Object.entries(state)) if (v !== "") p.set(k, v);
  return p;
}

// A list's loader: `load(push)` saves the state in the URL, asks the API for `path` with the
// list's query (and `extra()`), and hands the page to `show(page, current)` unless a newer load
// started meanwhile (`current()` says whether one has since, for a show that waits on more);
// `cancel()`, when the page is left, drops what is on its way.
export function listLoader(path, state, save, show, extra = () => ({})) {
  let seq = 0;
  async function load(push = false) {
    save(push);
    const mine = ++seq;
    const page = await api(`${path}?${listQuery(state, extra())}`);
    if (mine === seq) await show(page, () => mine === seq);
  }
  return { load, cancel: () => { seq++; } };
}

// A page of a list as a table (class `list <name>`) with sortable headers, `row(item)` per
// item, and the pager; a sort or a page sets the state and calls `reload(true)`.
export function listTable(page, { name, what, columns, state, reload, row }) {
  return [
    h("div", { class: "table-wrap" }, h("table", { class: `list ${name}` },
      sortHeaders(columns, state.sort, (s) => { state.sort = s; state.offset = 0; reload(true); }),
      h("tbody", {}, page.items.map(row)))),
    pager(page, what, (off) => { state.offset = off; reload(true); }),
  ];
}

// A search box that narrows the list as one types (debounced).
export function searchBox(id, label, value, onSearch) {
  let timer = null;
  const input = h("input", { id, type: "search", value, placeholder: label, "aria-label": label, autocomplete: "off",
    oninput: () => { clearTimeout(timer); timer = setTimeout(() => onSearch(input.value.trim()), 250); } });
  return h("label", { class: "search", for: id }, h("span", { class: "visually-hidden" }, label), input);
}

// Table headers: [label, sortField | null]; a click sorts ascending, a second descending.
export function sortHeaders(columns, sort, onSort) {
  return h("thead", {}, h("tr", {}, columns.map(([label, field, cls]) => {
    if (!field) return h("th", { scope: "col", class: cls }, label);
    const dir = sort === field ? "ascending" : sort === `-${field}` ? "descending" : "none";
    const next = dir === "ascending" ? `-${field}` : field;
    return h("th", { scope: "col", class: cls, "aria-sort": dir, "data-sort": field },
      h("button", { type: "button", class: "sort", title: `sort by ${label}`, onclick: () => onSort(next) },
        label, h("span", { class: "sort-mark", "aria-hidden": "true" }, dir === "ascending" ? " ▲" : dir === "descending" ? " ▼" : " ↕")));
  })));
}

// "1–50 of 312" with previous/next; `what` names the rows.
export function pager(page, what, onOffset) {
  const { offset, limit, total } = page;
  if (!total) return "";
  return h("nav", { class: "pager", "aria-label": `${what} pages` },
    h("button", { type: "button", class: "prev", disabled: offset === 0, onclick: () => onOffset(Math.max(0, offset - limit)) }, "← Previous"),
    h("span", { class: "range", "aria-live": "polite" }, `${offset + 1}–${Math.min(offset + limit, total)} of ${total} ${what}`),
    h("button", { type: "button", class: "next", disabled: offset + limit >= total, onclick: () => onOffset(offset + limit) }, "Next →"));
}

// Indented JSON with arrays of numbers or strings kept on one line (DH rows, polygons).
export function prettyJSON(v, indent = "") {
  if (Array.isArray(v)) {
    if (v.every((x) => x === null || typeof x !== "object")) return `[${v.map((x) => JSON.stringify(x)).join(", ")}]`;
    const inner = indent + "  ";
    return `[\n${v.map((x) => inner + prettyJSON(x, inner)).join(",\n")}\n${indent}]`;
  }
  if (v !== null && typeof v === "object") {
    const inner = indent + "  ";
    const items = Object.entries(v).map(([k, x]) => `${inner}${JSON.stringify(k)}: ${prettyJSON(x, inner)}`);
    return items.length ? `{\n${items.join(",\n")}\n${indent}}` : "{}";
  }
  return JSON.stringify(v);
}

const show = (v) => (v === undefined ? h("em", { class: "muted" }, "absent") : h("code", {}, JSON.stringify(v)));

// kind: {title, base: "/systems" | "/parameter-sets", fetchRevision(n), extraFields(), bodyFor(doc, fields)}
export function revisionsView(record, kind, ctx, onChanged) {
  const revs = record.revisions;
  const viewer = h("div", { class: "doc-view" });
  const pick = (id, sel) => h("select", { id }, revs.map((r) => h("option", { value: r.revision, selected: r.revision === sel }, `rev ${r.revision}`)));
  const left = pick("rev-a", Math.max(1, revs.length - 1)), right = pick("rev-b", revs.length);
  const diffOut = h("div", { class: "diff table-wrap", "aria-live": "polite" });
  const runDiff = async () => {
    const [ra, rb] = await Promise.all([kind.fetchRevision(Number(left.value)), kind.fetchRevision(Number(right.value))]);
    const d = diff(ra.document, rb.document);
    diffOut.replaceChildren(d.length ? h("table", { class: "list diff-table" },
      h("thead", {}, h("tr", {}, h("th", { scope: "col" }, "field"), h("th", { scope: "col" }, `rev ${ra.revision}`), h("th", { scope: "col" }, `rev ${rb.revision}`))),
      h("tbody", {}, d.map((x) => h("tr", {}, h("td", {}, h("code", {}, x.path)), h("td", { class: "before" }, show(x.before)), h("td", { class: "after" }, show(x.after))))))
      : h("p", { class: "muted" }, `Revisions ${ra.revision} and ${rb.revision} have the same document.`));
  };
  const viewRev = async (n) => {
    const r = await kind.fetchRevision(n);
    viewer.replaceChildren(h("h3", {}, `Revision ${r.revision}`), h("p", { class: "muted small" }, `${r.comment || "no comment"} · ${fmtTime(r.created_at)} · sha256 ${r.sha256.slice(0, 12)}…`),
      ...(r.warnings?.length ? [h("ul", { class: "warnings" }, r.warnings.map((w) => h("li", {}, w)))] : []),
      ...(kind.docView ? [kind.docView(r)] : []),
      h("details", { class: "raw-json", open: true }, h("summary", {}, "raw JSON"), h("pre", { class: "json" }, prettyJSON(r.document))));
  };
  const table = h("table", { class: "list" },
    h("thead", {}, h("tr", {}, ["Revision", "Comment", "Created", ""].map((t) => h("th", { scope: "col" }, t)))),
    h("tbody", {}, [...revs].reverse().map((r) => h("tr", {}, h("td", {}, `rev ${r.revision}`), h("td", {}, r.comment || "–"), h("td", {}, fmtTime(r.created_at)),
      h("td", {}, h("button", { type: "button", class: "link", onclick: () => viewRev(r.revision) }, "view"))))));
  const parts = [h("section", { class: "card" }, h("h2", {}, "Revisions"), h("div", { class: "table-wrap" }, table), viewer)];
  if (revs.length > 1) {
    parts.push(h("section", { class: "card" }, h("h2", {}, "Compare two revisions"),
      h("div", { class: "row" }, h("label", { for: "rev-a" }, "from "), left, h("label", { for: "rev-b" }, " to "), right,
        h("button", { type: "button", onclick: runDiff }, "Show differences")), diffOut));
  }
  if (ctx.user.role === "admin") parts.push(newRevisionForm(record, kind, onChanged));
  viewRev(revs[revs.length - 1].revision);
  if (revs.length > 1) runDiff();
  return parts;
}

function newRevisionForm(record, kind, onChanged) {
  const file = h("input", { type: "file", id: "rev-file", accept: ".json,application/json" });
  const comment = h("input", { id: "rev-comment", maxlength: 2000, placeholder: "what changed and why" });
  const extra = kind.extraFields ? kind.extraFields(record) : [];
  const err = h("div");
  return h("form", { class: "card", onsubmit: async (e) => {
    e.preventDefault();
    err.replaceChildren();
    if (!file.files[0]) { err.replaceChildren(h("p", { class: "form-error" }, "Choose a JSON file.")); return; }
    let doc;
    try { doc = JSON.parse(await file.files[0].text()); } catch (x) {
      err.replaceChildren(h("p", { class: "form-error", role: "alert" }, `${file.files[0].name} is not valid JSON: ${x.message}`)); return;
    }
    try {
      const saved = await api(`${kind.base}/${record.id}/revisions`, { method: "POST", body: kind.bodyFor(doc, comment.value, extra) });
      toast("New revision saved");
      onChanged(saved);
    } catch (x) { err.replaceChildren(problemView(x)); }
  } }, h("h2", {}, "Upload a new revision"),
    h("p", { class: "muted small" }, "Revisions are never edited in place: the new document becomes the next revision, and existing analyses keep pointing at the revision they used."),
    h("label", { for: "rev-file" }, "Document (JSON)"), file, h("label", { for: "rev-comment" }, "Comment"), comment, ...extra.map((x) => x.el), err,
    h("button", { type: "submit", class: "primary" }, "Save revision"));
}
