// The lines of an uploaded file that an error points at, shown under the error so the fix is
// obvious: the engine's problem+json `errors[]` carry the file (`source`), the 1-based line
// (`row`) and the column's name in the file's header (`column`).
import { h } from "./dom.js";

const MAX_BYTES = 50 * 2 ** 20; // a larger file is not read back into the page

// The first error with a line, and the file of `files` it names (by its `source`; with one
// file, that one): { error, file }, or null.
export function locate(errors, files) {
  for (const error of errors || []) {
    if (!Number.isInteger(error.row)) continue;
    const file = files.find((f) => f.name === error.source) || (files.length === 1 ? files[0] : null);
    if (file) return { error, file };
  }
  return null;
}

// Lines row-2 … row+2 of a CSV `text` (row 1-based): [{ n, text, bad }], the bad line (`row`)
// with `cells` [before, the cell, after] when `column` names a column of the header (the first
// line that is neither blank nor a # comment, names trimmed); null when there is no such line.
export function excerpt(text, row, column) {
  const lines = text.split(/\r?\n/);
  const i = row - 1;
  if (i < 0 || i >= lines.length) return null;
  const header = lines.find((l) => l.trim() && !l.trimStart().startsWith("#"));
  const col = column && header ? header.split(",").map((c) => c.trim()).indexOf(column) : -1;
  const out = [];
  for (let k = Math.max(0, i - 2); k < Math.min(lines.length, i + 3); k++) {
    const line = { n: k + 1, text: lines[k], bad: k === i };
    if (k === i && col >= 0) {
      const cells = lines[k].split(",");
      line.cells = [cells.slice(0, col).join(",") + (col ? "," : ""), cells[col] ?? "",
        col + 1 < cells.length ? "," + cells.slice(col + 1).join(",") : ""];
    }
    out.push(line);
  }
  return out;
}

// The figure of the offending line of the file (among `files`) that the ApiError `err` points
// at, with its neighbours and the cell marked; "" when it points at none.
export async function offendingLine(files, err) {
  const found = locate(err.problem?.errors, files.filter(Boolean));
  if (!found || found.file.size > MAX_BYTES) return "";
  const { error: e, file } = found;
  const lines = excerpt(await file.text(), e.row, e.column);
  if (!lines) return "";
  const rows = lines.map((l) => h("div", { class: l.bad ? "bad" : "" }, h("span", { class: "ln" }, String(l.n)),
    l.cells ? h("span", {}, l.cells[0], h("mark", {}, l.cells[1]), l.cells[2]) : l.text));
  return h("figure", { class: "source" },
    h("figcaption", {}, `${file.name}, line ${e.row}${e.column ? `, column ${e.column}` : ""}`), h("pre", {}, rows));
}
