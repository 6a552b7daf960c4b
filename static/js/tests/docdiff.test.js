// Unit tests of the revision diff (static/js/docdiff.js), run by Node's test runner
// (tests/app/test_js_units.py). Expected rows are written out by hand.
import { test } from "node:test";
import assert from "node:assert/strict";
import { diff, flatten } from "../docdiff.js";

const body = (name, parent, xyz) => ({ name, joint: `${name}_j`, parent, xyz });

test("a list of named objects is compared by name: one body held, one body gone", () => {
  const before = { arm: { tree: { bodies: [body("lift", null, [0, 0, 0.2]), body("head", "lift", [0, 0, 0.4]), body("arm1", "lift", [0.1, 0, 0.3])] } } };
  const after = { arm: { tree: { bodies: [body("lift", null, [0, 0, 0.2]), body("arm1", "lift", [0.1, 0, 0.3])] } } };
  assert.deepEqual(diff(before, after), [
    { path: "arm.tree.bodies[head].joint", before: "head_j", after: undefined },
    { path: "arm.tree.bodies[head].name", before: "head", after: undefined },
    { path: "arm.tree.bodies[head].parent", before: "lift", after: undefined },
    { path: "arm.tree.bodies[head].xyz.0", before: 0, after: undefined },
    { path: "arm.tree.bodies[head].xyz.1", before: 0, after: undefined },
    { path: "arm.tree.bodies[head].xyz.2", before: 0.4, after: undefined },
  ]);
});

test("plain arrays (MDH rows, polygons) and duplicate names keep their indices", () => {
  assert.deepEqual(flatten({ dh: [[0, 1], [2, 3]] }), { "dh.0.0": 0, "dh.0.1": 1, "dh.1.0": 2, "dh.1.1": 3 });
  assert.deepEqual(Object.keys(flatten({ b: [{ name: "x", v: 1 }, { name: "x", v: 2 }] })), ["b.0.name", "b.0.v", "b.1.name", "b.1.v"]);
  assert.deepEqual(diff({ a: 1 }, { a: 1 }), []);
  assert.deepEqual(flatten({ e: [], o: {} }), { e: "[]", o: "{}" });
});
