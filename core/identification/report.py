"""The identification report: a JSON dict and a self-contained HTML document (inline SVG).

Contents (thesis Tables 4.3 / 4.4 and Figs. 4.3-4.9): settings and data quality per log,
RMSE per wrench component before / after with M = N - r and the noise floor, the parameter
table with sigma, condition numbers, measured vs simulated per component and residuals for
the identification log (one averaged period when periodic) and every cross-validation log.
"""

from __future__ import annotations

from html import escape
from typing import Any

from tipover.core.identification.pipeline import IdentificationResult, LogResult
from tipover.core.identification.result import provenance
from tipover.core.identification.sensor import WRENCH_COLUMNS
from tipover.core.identification.svg import line_plot

UNITS = ("N", "N", "N", "N m", "N m", "N m")
PLOT_SECONDS = 20.0
"""Cross-validation plots show the first 20 s of the log."""


def report_dict(res: IdentificationResult) -> dict[str, Any]:
    est, model = res.estimate, res.model
    return {
        "model": model.kind,
        "parameters": [
            {"name": n, "prior": float(p), "estimate": float(v), "std": float(s), "at_bound": bool(b)}
            for n, p, v, s, b in zip(
                est.names, model.prior_theta, est.theta, est.std, est.at_bound, strict=True
            )
        ],
        "wrench_parameters": dict(zip(model.grouping.names, map(float, res.kappa), strict=True)),
        "condition_number": est.cond,
        "condition_number_unit_columns": est.cond_scaled,
        "chi2_dof": est.chi2_dof,
        "dof": est.dof,
        "covariance_scaled": est.covariance_scaled,
        "noise_std": dict(zip(WRENCH_COLUMNS, est.sigma_s.tolist(), strict=True)),
        "noise_source": est.noise_source,
        "before_means": "kappa_f* (thesis 3.61: unknown entries zero, rotor inertias in JzzR1/JzzR2)"
        if model.kind == "ext"
        else "the prior parameter set",
        "offset": res.offset,
        "logs": [
            {
                "source": lr.processed.source,
                "role": lr.role,
                "sha256": lr.sha256,
                "rmse": lr.rmse,
                "processing": lr.processed.info,
            }
            for lr in res.logs
        ],
        "provenance": provenance(res),
        "warnings": res.warnings,
    }


def _table(head: list[str], rows: list[list[str]]) -> str:
    h = "".join(f"<th>{escape(x)}</th>" for x in head)
    b = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{b}</table>"


def _rmse_rows(lr: LogResult) -> list[list[str]]:
    t = lr.rmse
    rows = [[f"RMSE {k}"] + [f"{t[k][c]:.4g}" for c in WRENCH_COLUMNS] for k in ("before", "after")]
    if "noise" in t:
        rows.append(["noise σ"] + [f"{t['noise'][c]:.4g}" for c in WRENCH_COLUMNS])
    return rows


def _log_plots(lr: LogResult) -> str:
    p = lr.processed
    if lr.role == "identification":
        t, meas, keep = p.t, p.f_meas_s, p.usable
        what = "period mean" if p.noise_std_s is not None else "measured"
    else:
        use = (p.index >= 0) & (p.t_raw - p.t_raw[0] <= PLOT_SECONDS)
        t, meas = p.t_raw[use] - p.t_raw[0], p.f_raw_meas_s[use]
        idx = p.index[use]
        before, after = lr.f_before_s[idx], lr.f_after_s[idx]
        keep = None
        what = "measured"
    if keep is not None:
        t, meas, before, after = t[keep], meas[keep], lr.f_before_s[keep], lr.f_after_s[keep]
    out = []
    for c, (name, unit) in enumerate(zip(WRENCH_COLUMNS, UNITS, strict=True)):
        out.append(
            line_plot(
                [(what, t, meas[:, c]), ("before", t, before[:, c]), ("after", t, after[:, c])],
                title=f"{name}: measured vs simulated",
                xlabel="t (s)",
                ylabel=unit,
            )
        )
        out.append(
            line_plot(
                [("measured − after", t, meas[:, c] - after[:, c])],
                title=f"{name}: residual after identification",
                xlabel="t (s)",
                ylabel=unit,
            )
        )
    return "<div class='plots'>" + "".join(out) + "</div>"


def report_html(res: IdentificationResult) -> str:
    d = report_dict(res)
    est = res.estimate
    params = _table(
        ["parameter", "prior", "estimate", "σ", "at bound"],
        [
            [
                r["name"],
                f"{r['prior']:.5g}",
                f"{r['estimate']:.5g}",
                f"{r['std']:.3g}",
                "yes" if r["at_bound"] else "",
            ]
            for r in d["parameters"]
        ],
    )
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>Identification report</title><style>"
        "body{font-family:sans-serif;max-width:1300px;margin:1em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;"
        "text-align:right}th{background:#f3f3f3}.plots{display:flex;flex-wrap:wrap;gap:6px}"
        ".warn{color:#a40}</style></head><body>",
        "<h1>Parameter identification from force-torque logs</h1>",
        f"<p>Model <b>{escape(res.model.kind)}</b>, {escape(d['provenance']['estimator'])}; weights "
        f"{escape(d['provenance']['weights'])}. Before = {escape(d['before_means'])}.</p>",
        f"<p>Condition number of the weighted regressor {est.cond:.4g} (unit columns {est.cond_scaled:.4g}); "
        f"χ²/dof = {est.chi2_dof:.4g} over {est.dof} dof.</p>",
    ]
    if res.warnings:
        parts.append("<ul>" + "".join(f"<li class='warn'>{escape(w)}</li>" for w in res.warnings) + "</ul>")
    parts += ["<h2>Parameters</h2>", params, "<h2>RMSE per wrench component (thesis Tables 4.3 / 4.4)</h2>"]
    for lr in res.logs:
        t = lr.rmse
        parts.append(
            f"<h3>{escape(lr.role)}: {escape(lr.processed.source)} (N = {t['N']}, r = {t['r']}, "
            f"M = {t['M']})</h3>"
        )
        parts.append(
            _table(["", *(f"{c} ({u})" for c, u in zip(WRENCH_COLUMNS, UNITS, strict=True))], _rmse_rows(lr))
        )
    parts.append("<h2>Data and processing</h2>")
    rows = []
    for lr in res.logs:
        i = lr.processed.info
        rows.append(
            [
                lr.processed.source,
                lr.role,
                str(i["samples"]),
                f"{i['sample_rate_hz']:.6g}",
                f"{i['cutoff_hz']:.4g} ({i['cutoff_rule']})",
                str(i.get("periods") or "-"),
                str(i["dropped"]["samples"]),
                str(i["saturated"]["samples"]),
                ", ".join(map(str, i["still_joints"])) or "-",
                lr.sha256[:16] + "…",
            ]
        )
    parts.append(
        _table(
            [
                "log",
                "role",
                "samples",
                "rate (Hz)",
                "cut-off (Hz)",
                "periods",
                "dropped",
                "saturated",
                "still joints",
                "SHA-256",
            ],
            rows,
        )
    )
    o = res.offset
    parts.append(
        f"<p>Offset from {escape(o['source'])} ({o['samples']} samples): mean "
        + ", ".join(f"{c} {v:.4g}" for c, v in zip(WRENCH_COLUMNS, o["mean"], strict=True))
        + "</p>"
    )
    for lr in res.logs:
        parts.append(f"<h2>{escape(lr.role)}: {escape(lr.processed.source)}</h2>")
        parts.append(_log_plots(lr))
    parts.append(
        f"<p>{escape(d['provenance']['tool']['name'])} {escape(d['provenance']['tool']['version'])}, "
        f"{escape(d['provenance']['date'])}</p></body></html>"
    )
    return "".join(parts)
