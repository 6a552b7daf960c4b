// PNG export of a uPlot plot: its canvas (axes, curves, shading) copied onto a white page with
// the title above and the legend (series colours and labels) below, downloaded as a file.

const PAD = 10;

function seriesColour(u, i) {
  const s = u.series[i];
  const c = typeof s.stroke === "function" ? s.stroke(u, i) : s.stroke;
  return typeof c === "string" ? c : "#111";
}

// Lay out legend entries in rows that fit the width (device pixels); returns [{x, y, colour, label}].
function legendLayout(ctx, u, width, r, top) {
  const items = [];
  let x = PAD * r, y = top;
  const line = 16 * r, swatch = 12 * r;
  for (let i = 1; i < u.series.length; i++) {
    const s = u.series[i];
    if (s.show === false || !s.label) continue;
    const w = swatch + 6 * r + ctx.measureText(String(s.label)).width + 16 * r;
    if (x + w > width - PAD * r && x > PAD * r) { x = PAD * r; y += line; }
    items.push({ x, y, colour: seriesColour(u, i), label: String(s.label) });
    x += w;
  }
  return { items, bottom: items.length ? y + line : top };
}

// The plot as a PNG Blob: title, the plot canvas, the legend.
export function plotPng(u, title = "") {
  const src = u.ctx.canvas;
  const r = src.width / Math.max(1, u.width || src.width); // the canvas's pixel ratio
  const out = document.createElement("canvas");
  const ctx = out.getContext("2d");
  const font = `${12 * r}px system-ui, sans-serif`;
  ctx.font = font;
  const titleH = title ? 24 * r : 0;
  const legend = legendLayout(ctx, u, src.width, r, 0);
  out.width = src.width;
  out.height = titleH + src.height + PAD * r + legend.bottom + PAD * r;
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, out.width, out.height);
  if (title) {
    ctx.fillStyle = "#111";
    ctx.font = `600 ${14 * r}px system-ui, sans-serif`;
    ctx.textBaseline = "middle";
    ctx.fillText(title, PAD * r, titleH / 2 + 2 * r);
  }
  ctx.drawImage(src, 0, titleH);
  ctx.font = font;
  ctx.textBaseline = "middle";
  const y0 = titleH + src.height + PAD * r;
  for (const it of legend.items) {
    ctx.fillStyle = it.colour;
    ctx.fillRect(it.x, y0 + it.y + 2 * r, 12 * r, 12 * r);
    ctx.fillStyle = "#111";
    ctx.fillText(it.label, it.x + 18 * r, y0 + it.y + 8 * r);
  }
  return new Promise((resolve, reject) => out.toBlob((b) => (b ? resolve(b) : reject(new Error("the plot could not be encoded as PNG"))), "image/png"));
}

// Download the plot as `filename` (a blob: URL in an <a download>, released afterwards).
export async function exportPng(u, filename, title = "") {
  const blob = await plotPng(u, title);
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = filename.endsWith(".png") ? filename : `${filename}.png`;
  a.hidden = true;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
  return blob;
}
