// Unit tests of the URDF tree helpers (static/js/urdf.js), run by Node's test runner
// (tests/app/test_js_units.py). Expected values are written out by hand.
import { test } from "node:test";
import assert from "node:assert/strict";
import { baseName, coordinates, formField, holdText, isIdentityMount, isPackageName, limitsText, mimicText, tidy, treeOrder } from "../urdf.js";

// base ─ lift (prismatic) ─┬─ arm1 ─ arm2 ─ finger1 ─ finger2 (mimic of finger1, ×-1)
//                          └─ head
const TREE = {
  base_link: "base_footprint",
  bodies: [
    { name: "lift", joint: "lift_j", type: "prismatic", parent: null, limits: [0, 0.35] },
    { name: "arm1", joint: "arm1_j", type: "revolute", parent: "lift", limits: [-1.5, 1.5] },
    { name: "head", joint: "head_j", type: "continuous", parent: "lift" },
    { name: "arm2", joint: "arm2_j", parent: "arm1" },
    { name: "finger1", joint: "f1_j", type: "prismatic", parent: "arm2", limits: [0, 0.04] },
    { name: "finger2", joint: "f2_j", type: "prismatic", parent: "arm2", mimic: { joint: "f1_j", multiplier: -1, offset: 0.01 } },
  ],
};

test("coordinates: the non-mimic joints in body order, q1…qn, their mimic followers", () => {
  const c = coordinates(TREE);
  assert.deepEqual(c.map((x) => [x.column, x.joint, x.type]), [
    ["q1", "lift_j", "prismatic"], ["q2", "arm1_j", "revolute"], ["q3", "head_j", "continuous"],
    ["q4", "arm2_j", "revolute"], ["q5", "f1_j", "prismatic"],
  ]);
  assert.deepEqual(c[4].followers, [{ joint: "f2_j", multiplier: -1, offset: 0.01 }]);
  assert.deepEqual(c[0].followers, []);
  assert.deepEqual(coordinates({}), []);
});

test("treeOrder: depth first from the platform, children in document order", () => {
  const order = treeOrder(TREE).map((r) => [r.body.name, r.depth, r.column]);
  assert.deepEqual(order, [
    ["lift", 0, "q1"], ["arm1", 1, "q2"], ["arm2", 2, "q4"], ["finger1", 3, "q5"], ["finger2", 3, null], ["head", 1, "q3"],
  ]);
  // a parent that is not a body hangs from the platform; every body is listed once
  const odd = treeOrder({ bodies: [{ name: "a", joint: "ja", parent: "ghost" }, { name: "b", joint: "jb", parent: "a" }] });
  assert.deepEqual(odd.map((r) => [r.body.name, r.depth]), [["a", 0], ["b", 1]]);
});

test("limitsText and mimicText: units by joint type", () => {
  assert.equal(limitsText([0, 0.35], "prismatic"), "0 … 0.35 m");
  assert.equal(limitsText([-1.308996939, 1.308996939], "revolute"), "-1.309 … 1.309 rad");
  assert.equal(limitsText(null, "continuous"), "none (continuous)");
  assert.equal(limitsText(null, "revolute"), "none");
  assert.equal(mimicText({ joint: "f1_j", multiplier: -1, offset: 0.01 }, "prismatic"), "= -1 × f1_j + 0.01 m");
  assert.equal(mimicText({ joint: "j", multiplier: 1, offset: -0.5 }, "revolute"), "= j - 0.5 rad");
  assert.equal(mimicText({ joint: "j" }, "revolute"), "= j");
  assert.equal(mimicText(null, "revolute"), "");
});

test("the form's helpers: hold text, file names, error fields", () => {
  assert.equal(holdText({ wheel_left_joint: 0, head_1_joint: 0.5 }), "wheel_left_joint=0, head_1_joint=0.5");
  assert.equal(holdText(undefined), "");
  assert.equal(baseName("example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf"), "tiago_no_hand.urdf");
  assert.equal(baseName("robot.urdf"), "robot.urdf");
  assert.ok(isPackageName("Tiago.TAR.GZ") && isPackageName("a.zip") && isPackageName("a.tgz"));
  assert.ok(!isPackageName("a.tar") && !isPackageName("robot.urdf"));
  const fields = ["file", "contacts", "hold"];
  assert.equal(formField({ field: "hold.wheel_left_joint" }, fields), "hold");
  assert.equal(formField({ field: "contacts" }, fields), "contacts");
  assert.equal(formField({ field: "content-type" }, fields), null);
  assert.equal(formField({ message: "no field" }, fields), null);
});

test("isIdentityMount and tidy", () => {
  assert.ok(isIdentityMount({ R_b_0: [[1, 0, 0], [0, 1, 0], [0, 0, 1]], p_b_0: [0, 0, 0] }));
  assert.ok(isIdentityMount(undefined));
  assert.ok(!isIdentityMount({ R_b_0: [[1, 0, 0], [0, -1, 0], [0, 0, -1]], p_b_0: [0, 0, 0] }));
  assert.ok(!isIdentityMount({ p_b_0: [0, 0, 0.2] }));
  assert.equal(tidy(-9.793554855974662e-14), 0);
  assert.equal(tidy(0.102), 0.102);
  assert.equal(tidy("x"), "x");
});
