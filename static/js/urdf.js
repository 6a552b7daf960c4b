// A URDF system's kinematic tree (`arm.tree`, core/model/tree.py) read for people, and the
// package import form's pure parts: no DOM here (unit-tested in tests/urdf.test.js).
import { fmt } from "./dom.js";

// A joint's unit: m for a prismatic joint, rad for a revolute or continuous one.
export const jointUnit = (type) => (type === "prismatic" ? "m" : "rad");

/**
 * The trajectory coordinates of a tree, in the order the engine numbers them: every body whose
 * joint is not a mimic, in body order (tree_from_spec). Each is
 * {index (1-based), column "q<index>", joint, type, limits, body, followers: [{joint, multiplier, offset}]}.
 */
export function coordinates(tree) {
  const bodies = tree?.bodies || [];
  const out = bodies.filter((b) => !b.mimic).map((b, i) => ({
    index: i + 1, column: `q${i + 1}`, joint: b.joint, type: b.type || "revolute",
    limits: b.limits || null, body: b.name, followers: [],
  }));
  const byJoint = new Map(out.map((c) => [c.joint, c]));
  for (const b of bodies) {
    if (b.mimic) byJoint.get(b.mimic.joint)?.followers.push({ joint: b.joint, multiplier: b.mimic.multiplier ?? 1, offset: b.mimic.offset ?? 0 });
  }
  return out;
}

/**
 * The bodies depth first from the platform, each with its depth (0: hangs from the platform)
 * and, unless it is a mimic, its coordinate column; children keep the document's order.
 * A body whose parent is not listed before it (an invalid document) hangs from the platform.
 */
export function treeOrder(tree) {
  const bodies = tree?.bodies || [];
  const names = new Set(bodies.map((b) => b.name));
  const kids = new Map();
  for (const b of bodies) {
    const p = b.parent != null && names.has(b.parent) && b.parent !== b.name ? b.parent : null;
    if (!kids.has(p)) kids.set(p, []);
    kids.get(p).push(b);
  }
  const column = new Map(coordinates(tree).map((c) => [c.joint, c.column]));
  const out = [], seen = new Set();
  const walk = (parent, depth) => {
    for (const b of kids.get(parent) || []) {
      if (seen.has(b.name)) continue;
      seen.add(b.name);
      out.push({ body: b, depth, column: b.mimic ? null : column.get(b.joint) ?? null });
      walk(b.name, depth + 1);
    }
  };
  walk(null, 0);
  for (const b of bodies) if (!seen.has(b.name)) out.push({ body: b, depth: 0, column: null }); // a cycle
  return out;
}

// "-1.309 … 1.309 rad", "0 … 0.35 m", "none (continuous)" or "none".
export function limitsText(limits, type) {
  if (type === "continuous") return "none (continuous)";
  if (!Array.isArray(limits) || limits.length !== 2) return "none";
  return `${fmt(limits[0], 4)} … ${fmt(limits[1], 4)} ${jointUnit(type)}`;
}

// A mimic joint's rule in words: "= 2 × leader + 0.1 rad".
export function mimicText(mimic, type) {
  if (!mimic) return "";
  const m = mimic.multiplier ?? 1, o = mimic.offset ?? 0;
  const scaled = m === 1 ? mimic.joint : `${fmt(m, 4)} × ${mimic.joint}`;
  return `= ${scaled}${o ? ` ${o < 0 ? "-" : "+"} ${fmt(Math.abs(o), 4)} ${jointUnit(type)}` : ""}`;
}

// A unit vector as "(0, 0, 1)".
export const vecText = (v, d = 4) => `(${(v || []).map((x) => fmt(x, d)).join(", ")})`;

// The form's hold field from a {joint: value} object: "a=0, b=0.5".
export const holdText = (hold) => Object.entries(hold || {}).map(([j, v]) => `${j}=${v}`).join(", ");

// The file name of a path ("a/b/robot.urdf" → "robot.urdf").
export const baseName = (path) => String(path || "").split(/[\\/]/).filter(Boolean).pop() || "";

// Whether a mount is the identity (S_0 = S_b), as URDF imports write it.
export function isIdentityMount(mount) {
  const R = mount?.R_b_0 || [[1, 0, 0], [0, 1, 0], [0, 0, 1]], p = mount?.p_b_0 || [0, 0, 0];
  return R.every((row, i) => row.every((x, j) => Math.abs(x - (i === j ? 1 : 0)) < 1e-12)) && p.every((x) => Math.abs(x) < 1e-12);
}

// A length that is zero up to rounding (1e-13 m from a URDF's sums) shown as 0.
export const tidy = (x) => (typeof x === "number" && Math.abs(x) < 1e-9 ? 0 : x);

// A package file the service takes, by its name.
export const PACKAGE_TYPES = [".zip", ".tar.gz", ".tgz"];
export const isPackageName = (name) => PACKAGE_TYPES.some((ext) => String(name).toLowerCase().endsWith(ext));

/**
 * Which form field a problem+json error belongs to: the field it names ("hold.j1" → "hold"),
 * or null when it names none the form has (shown above the form's fields then).
 */
export function formField(error, fields) {
  const f = String(error?.field || "").split(".")[0].split("[")[0];
  return f && fields.includes(f) ? f : null;
}
