"""Small static SVG line plots for the self-contained HTML report (no external assets)."""

from __future__ import annotations

import math
from html import escape

import numpy as np

MAX_POINTS = 800
"""Points per series drawn (longer series are thinned by a stride)."""
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e")


def nice_ticks(lo: float, hi: float, count: int = 5) -> list[float]:
    """About ``count`` round tick values covering [lo, hi]."""
    if not hi > lo:
        return [lo]
    raw = (hi - lo) / count
    step = 10 ** math.floor(math.log10(raw))
    step *= next(m for m in (1, 2, 5, 10) if m * step >= raw)
    start = math.ceil(lo / step) * step
    return [start + i * step for i in range(int((hi - start) / step + 1e-9) + 1)]


def line_plot(
    series: list[tuple[str, np.ndarray, np.ndarray]],
    *,
    title: str,
    xlabel: str,
    ylabel: str,
    width: int = 620,
    height: int = 210,
) -> str:
    """SVG of (label, x, y) series on shared axes."""
    left, right, top, bottom = 58, 10, 22, 34
    xs = np.concatenate([s[1] for s in series])
    ys = np.concatenate([s[2] for s in series])
    x0, x1 = float(xs.min()), float(xs.max())
    y0, y1 = float(np.nanmin(ys)), float(np.nanmax(ys))
    if y1 - y0 < 1e-12:
        y0, y1 = y0 - 1.0, y1 + 1.0
    pad = 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad
    x1 = x1 if x1 > x0 else x0 + 1.0
    pw, ph = width - left - right, height - top - bottom

    def X(v: np.ndarray) -> np.ndarray:
        return left + (v - x0) / (x1 - x0) * pw

    def Y(v: np.ndarray) -> np.ndarray:
        return top + (y1 - v) / (y1 - y0) * ph

    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="10">',
        f'<text x="{left}" y="14" font-size="12" font-weight="bold">{escape(title)}</text>',
        f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="#999"/>',
    ]
    for v in nice_ticks(y0, y1):
        y = float(Y(np.array(v)))
        out.append(
            f'<line x1="{left}" x2="{left + pw}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>'
            f'<text x="{left - 4}" y="{y + 3:.1f}" text-anchor="end">{v:.4g}</text>'
        )
    for v in nice_ticks(x0, x1):
        x = float(X(np.array(v)))
        out.append(f'<text x="{x:.1f}" y="{top + ph + 12}" text-anchor="middle">{v:.4g}</text>')
    out.append(f'<text x="{left + pw / 2}" y="{height - 4}" text-anchor="middle">{escape(xlabel)}</text>')
    out.append(
        f'<text x="12" y="{top + ph / 2}" transform="rotate(-90 12 {top + ph / 2})" '
        f'text-anchor="middle">{escape(ylabel)}</text>'
    )
    for i, (label, x_i, y_i) in enumerate(series):
        step = max(1, len(x_i) // MAX_POINTS)
        px, py = X(np.asarray(x_i)[::step]), Y(np.asarray(y_i)[::step])
        pts = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px, py, strict=True) if np.isfinite(b))
        color = COLORS[i % len(COLORS)]
        out.append(f'<polyline fill="none" stroke="{color}" stroke-width="1" points="{pts}"/>')
        out.append(
            f'<text x="{left + pw - 4}" y="{top + 12 + 11 * i}" text-anchor="end" fill="{color}">'
            f"{escape(label)}</text>"
        )
    out.append("</svg>")
    return "".join(out)
