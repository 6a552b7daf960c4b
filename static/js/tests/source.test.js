// Unit tests of the offending-line excerpt (static/js/source.js), run by Node's test runner
// (tests/app/test_js_units.py). Expected values are written out by hand.
import { test } from "node:test";
import assert from "node:assert/strict";
import { excerpt, locate } from "../source.js";

const CSV = "# a comment\nt, q1, q2\n0,0,0\n0.01,0,zz\n0.02,0,0\n0.03,0,0\n0.04,0,0\n";

test("excerpt: two lines either side, the bad one split around its column", () => {
  assert.deepEqual(excerpt(CSV, 4, "q2"), [
    { n: 2, text: "t, q1, q2", bad: false },
    { n: 3, text: "0,0,0", bad: false },
    { n: 4, text: "0.01,0,zz", bad: true, cells: ["0.01,0,", "zz", ""] },
    { n: 5, text: "0.02,0,0", bad: false },
    { n: 6, text: "0.03,0,0", bad: false },
  ]);
});

test("excerpt: the header skips comment lines and trims names; a middle column", () => {
  const bad = excerpt(CSV, 4, "q1").find((l) => l.bad);
  assert.deepEqual(bad.cells, ["0.01,", "0", ",zz"]);
  const first = excerpt(CSV, 4, "t").find((l) => l.bad);
  assert.deepEqual(first.cells, ["", "0.01", ",0,zz"]);
});

test("excerpt: near the ends, CRLF, no or unknown column, no such line", () => {
  assert.deepEqual(excerpt("a,b\r\n1,2\r\n", 1, null).map((l) => l.n), [1, 2, 3]);
  assert.equal(excerpt("a,b\r\n1,2\r\n", 2, "c").find((l) => l.bad).cells, undefined);
  assert.equal(excerpt("a,b\n", 0, "a"), null);
  assert.equal(excerpt("a,b\n", 9, "a"), null);
});

test("locate: the file an error names, the only file, or none", () => {
  const offset = { name: "offset.csv" }, log = { name: "log.csv" };
  const errors = [{ field: "file" }, { source: "log.csv", row: 8, column: "fx" }];
  assert.deepEqual(locate(errors, [offset, log]), { error: errors[1], file: log });
  assert.equal(locate([{ source: "other.csv", row: 3 }], [offset, log]), null);
  assert.deepEqual(locate([{ row: 3 }], [log]), { error: { row: 3 }, file: log });
  assert.deepEqual(locate([{ source: "upload", row: 3 }], [log]).file, log);
  assert.equal(locate([{ field: "name" }], [log]), null);
  assert.equal(locate(undefined, [log]), null);
});
