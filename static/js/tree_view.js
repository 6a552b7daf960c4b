// A URDF system's revision for people: the wrench frame and units, the kinematic tree under the
// platform, the trajectory coordinates (CSV columns q1…qn ↔ joint names), the held joints, the
// support polygon with its contact links, the platform's mass, COM and inertia, and where the
// document came from (the URDF file and its sha256, the package's).
import { badge, fmt, h } from "./dom.js";
import { polygonSection } from "./support_polygon.js";
import { baseName, coordinates, isIdentityMount, jointUnit, limitsText, mimicText, treeOrder, vecText } from "./urdf.js";

const num = (x, d = 4) => h("td", { class: "num" }, fmt(x, d));
const table = (cls, head, rows) => h("div", { class: "table-wrap" }, h("table", { class: `list ${cls}` },
  h("thead", {}, h("tr", {}, head.map((t) => h("th", { scope: "col" }, t)))), h("tbody", {}, rows)));
const kv = (pairs, cls = "") => h("dl", { class: `kv ${cls}` }, pairs.filter(Boolean).flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, v)]));
const sha = (s) => h("code", { class: "sha" }, s || "–");

export const isTreeSystem = (doc) => Boolean(doc?.arm?.tree);

export function treeSystemView(rev, flagText) {
  const doc = rev.document || {};
  const tree = doc.arm.tree, platform = doc.platform || {};
  const base = tree.base_link || "S_0";
  const coords = coordinates(tree);
  const parts = [kv([
    ["wrench frame", h("span", { class: "wrench-frame" }, h("code", {}, base), " (the base link, z up; the support polygon and the platform below are in it)")],
    ["units", "lengths m, angles rad, masses kg, inertias kg·m², forces N, moments N·m"],
    ["gravity", `${fmt(doc.gravity ?? 9.81, 4)} m/s² along −z`],
    ["flag below", flagText],
    ["coordinates", `${coords.length} (the trajectory's joint columns)`],
    ["tool", tree.tool?.body ? h("span", {}, h("code", {}, tree.tool.body), " (payloads are held here)") : "the last body"],
  ], "system-facts")];
  parts.push(h("h4", {}, "Kinematic tree (URDF)"), treeList(tree, base));
  parts.push(h("h4", {}, "Trajectory coordinates"),
    h("p", { class: "muted small" }, `A CSV names each coordinate by its column q1…q${coords.length} or by its joint name; velocities qd1… or NAME_d, accelerations qdd1… or NAME_dd.`),
    coords.length ? table("coordinates", ["column", "joint", "type", "limits", ...(coords.some((c) => c.followers.length) ? ["also moves (mimic)"] : [])],
      coords.map((c) => h("tr", { "data-column": c.column, "data-joint": c.joint },
        h("td", {}, h("code", {}, c.column)), h("td", { class: "joint" }, h("code", {}, c.joint)), h("td", {}, c.type), h("td", { class: "num" }, limitsText(c.limits, c.type)),
        ...(coords.some((x) => x.followers.length) ? [h("td", {}, c.followers.map((f) => `${f.joint} ${mimicText({ joint: c.joint, ...f }, c.type)}`).join("; ") || "–")] : []))))
      : h("p", { class: "muted" }, "No moving joint: every joint is fixed or held."));
  const held = Object.entries(tree.held || {});
  parts.push(h("h4", {}, "Held joints"),
    held.length ? [h("p", { class: "muted small" }, "Held at a constant value (no trajectory moves them); their placement is already in the tree."),
      table("held", ["joint", "value", "unit"], held.map(([j, v]) => h("tr", { "data-joint": j }, h("td", {}, h("code", {}, j)), num(v), h("td", {}, "rad (m if prismatic)"))))]
      : h("p", { class: "muted" }, "None."));
  const contacts = platform.contacts || doc.source?.contacts || [];
  parts.push(...polygonSection(platform));
  if (contacts.length) parts.push(h("p", { class: "contacts" }, `Contact links (${contacts.length}), the links the robot stands on: `,
    h("span", { class: "contact-list" }, contacts.flatMap((c, i) => [i ? ", " : "", h("code", {}, c)]))));
  parts.push(...platformPart(platform), ...mountPart(doc.mount));
  if (platform.assumptions?.length) parts.push(h("h4", {}, "Assumptions"), h("ul", {}, platform.assumptions.map((a) => h("li", {}, a))));
  parts.push(...sourcePart(doc, rev));
  return h("div", { class: "doc-tables system-tables tree-system" }, ...parts);
}

// platform (base link NAME) and under it each body: joint, type, coordinate, axis, limits, mimic.
function treeList(tree, base) {
  const rows = treeOrder(tree);
  const item = ({ body: b, column }) => h("li", { "data-body": b.name, "data-joint": b.joint },
    h("div", { class: "node" }, h("strong", {}, b.name), " ", h("span", { class: "muted" }, "· joint"), " ", h("code", {}, b.joint), " ",
      badge(b.type || "revolute", "joint"), column ? [" ", h("span", { class: "coord" }, column)] : "",
      h("span", { class: "facts" }, `axis ${vecText(b.axis || [0, 0, 1])}`, " · ", `limits ${b.mimic ? "from its leader" : limitsText(b.limits, b.type)}`,
        b.mimic ? [" · ", h("span", { class: "mimic" }, `mimic: ${b.joint} ${mimicText(b.mimic, b.type)}`)] : ""),
      b.links?.length ? h("div", { class: "muted small merged" }, `with fixed links: ${b.links.map((l) => l.name).join(", ")}`) : ""));
  // nest the flat depth-first list: a body's children follow it with depth + 1
  const top = h("ul", {}), stack = [top];
  let last = null;
  for (const r of rows) {
    while (stack.length > r.depth + 1) stack.pop();
    if (stack.length < r.depth + 1 && last) { const ul = h("ul", {}); last.append(ul); stack.push(ul); }
    last = item(r);
    stack[stack.length - 1].append(last);
  }
  return h("div", { class: "kin-tree" }, h("div", { class: "root" }, h("strong", {}, "platform"), " (base link ", h("code", {}, base), ")"), top);
}

function platformPart(platform) {
  const b = (platform.bodies || [])[0];
  if (!b) return [];
  const [xx, xy, xz, yy, yz, zz] = b.inertia || [];
  const parts = [h("h4", {}, "Platform: the lower subsystem (the links no coordinate moves)"),
    kv([["mass", h("span", { class: "platform-mass" }, `${fmt(b.mass, 4)} kg`)],
      ["COM", h("span", { class: "platform-com" }, `${vecText(b.com)} m`)],
      b.assumed ? ["note", [badge("assumed"), " ", b.note || ""]] : b.note ? ["note", b.note] : null])];
  if (b.inertia) {
    parts.push(h("p", { class: "muted small" }, "Inertia about the COM, axes of the base link (kg·m²):"),
      table("inertia", ["", "x", "y", "z"], [["x", xx, xy, xz], ["y", xy, yy, yz], ["z", xz, yz, zz]].map(([axis, ...r]) =>
        h("tr", {}, h("th", { scope: "row" }, axis), ...r.map((x) => num(x))))));
  }
  if ((platform.bodies || []).length > 1) {
    parts.push(table("bodies", ["body", "mass (kg)", "COM x (m)", "COM y (m)", "COM z (m)"],
      platform.bodies.map((x) => h("tr", {}, h("td", {}, x.name || "–"), num(x.mass), ...(x.com || [null, null, null]).map((c) => num(c))))));
  }
  const d = platform.drive;
  if (d) {
    parts.push(h("h4", {}, "Drive (moving-platform analyses)"), kv([["wheel radius", `${fmt(d.wheel_radius, 4)} m`], ["track", `${fmt(d.track, 4)} m`],
      ["l_F", `${fmt(d.l_F, 4)} m`], d.yaw_inertia != null ? ["yaw inertia", `${fmt(d.yaw_inertia, 4)} kg·m²`] : null]));
  }
  return parts;
}

function mountPart(mount) {
  if (!mount || isIdentityMount(mount)) return [];
  return [h("h4", {}, "Mount: the tree's base S₀ in the platform frame S_b"),
    table("mount", ["", "x₀", "y₀", "z₀", "p_b_0 (m)"], ["x_b", "y_b", "z_b"].map((axis, i) =>
      h("tr", {}, h("th", { scope: "row" }, axis), ...(mount.R_b_0?.[i] || [null, null, null]).map((x) => num(x)), num(mount.p_b_0?.[i]))))];
}

function sourcePart(doc, rev) {
  const s = doc.source;
  if (!s && !rev.package_key) return [];
  const links = doc.parameters?.links || [];
  const total = links.reduce((m, l) => m + (Array.isArray(l) ? l[9] || 0 : 0), 0);
  const hold = Object.entries(s?.hold || {});
  return [h("h4", {}, "Where it came from"), kv([
    s?.urdf ? ["URDF file", h("span", { class: "urdf-file" }, h("strong", {}, baseName(s.urdf)), s.urdf !== baseName(s.urdf) ? [" ", h("span", { class: "muted small" }, `(${s.urdf} in the package)`)] : "")] : null,
    s?.sha256 ? ["URDF sha256", sha(s.sha256)] : null,
    ["package sha256", rev.package_key ? h("span", { class: "package-sha" }, sha(rev.package_key)) : h("span", { class: "muted" }, "not imported from a package (a system file)")],
    s?.base_link ? ["base link", h("code", {}, s.base_link)] : null,
    hold.length ? ["held as asked", hold.map(([j, v]) => `${j} = ${v}`).join(", ")] : null,
    s?.package_dirs?.length ? ["package folders", s.package_dirs.map((d) => (d === "." ? "the package root" : d)).join(", ")] : null,
    links.length ? ["inertials", `${links.length} bodies, ${fmt(total, 4)} kg in all (the moving bodies' URDF <inertial> elements, the system's own parameter set)`] : null,
  ], "source-facts"),
  ...(s?.warnings?.length ? [h("p", { class: "small" }, "Import warnings:"), h("ul", { class: "warnings import-warnings" }, s.warnings.map((w) => h("li", {}, w)))] : [])];
}
