// The differences of two JSON documents (two revisions of a system or a parameter set), as
// {path, before, after} rows. A list of objects that each carry a unique "name" (a URDF tree's
// bodies and merged links, a platform's bodies) is compared by name, so holding one joint shows
// the body that went away instead of every later body shifted by one index.

function byName(list) {
  if (!list.length || !list.every((v) => v !== null && typeof v === "object" && !Array.isArray(v) && typeof v.name === "string")) return null;
  const names = list.map((v) => v.name);
  return new Set(names).size === names.length ? names : null;
}

// Flatten a JSON document to {path: value}: "arm.dh.2.1", "arm.tree.bodies[arm_1_link].xyz".
export function flatten(doc, prefix = "", out = {}) {
  if (doc !== null && typeof doc === "object") {
    const names = Array.isArray(doc) ? byName(doc) : null;
    const entries = Array.isArray(doc)
      ? doc.map((v, i) => [names ? `[${names[i]}]` : String(i), v])
      : Object.entries(doc);
    if (!entries.length) out[prefix || "(root)"] = Array.isArray(doc) ? "[]" : "{}";
    for (const [k, v] of entries) {
      const path = !prefix ? k : k.startsWith("[") ? `${prefix}${k}` : `${prefix}.${k}`;
      flatten(v, path, out);
    }
  } else {
    out[prefix || "(root)"] = doc;
  }
  return out;
}

export function diff(a, b) {
  const fa = flatten(a), fb = flatten(b);
  const keys = [...new Set([...Object.keys(fa), ...Object.keys(fb)])].sort();
  return keys.filter((k) => JSON.stringify(fa[k]) !== JSON.stringify(fb[k]))
    .map((k) => ({ path: k, before: fa[k], after: fb[k] }));
}
