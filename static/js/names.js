// Trajectory names by id, fetched once per id and cached for the session; the edge palette.
import { api } from "./api.js";

// Edge identity colours, e1 first: Okabe & Ito's colour-blind-safe set, ordered so that the
// look-alike pairs (the two blues; orange, vermillion and yellow) are never neighbouring
// edges. app/viz/scene.py EDGE_PALETTE is the same list (tests/app/test_viz.py checks).
export const EDGE_PALETTE = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#000000", "#D55E00", "#56B4E9", "#F0E442"];
export const edgeColor = (i) => EDGE_PALETTE[(i - 1) % EDGE_PALETTE.length];

const cache = new Map();

export async function trajectoryNames(ids) {
  const missing = [...new Set(ids)].filter((id) => !cache.has(id));
  await Promise.all(missing.map(async (id) => {
    try { cache.set(id, (await api(`/trajectories/${id}`)).name); } catch { cache.set(id, null); }
  }));
  return new Map(ids.map((id) => [id, cache.get(id)]));
}
