"""The identified parameter set as a parameter document (``PARAMS.json``).

Thesis Table 3.4 arms: ``"format": "wrench"`` with the 41 ``values``; other arms:
``"format": "standard"`` with the standard set nearest the prior that groups to the
identified values.  Both carry ``std`` (one sigma per estimated grouped name),
``covariance`` ({names, matrix} over the same names, SI units squared) and ``provenance``
(logs with SHA-256, settings, date, tool version).  Parameters not estimated (``ext``: the
known kappa) carry no spread.
"""

from __future__ import annotations

import datetime as dt
from importlib import metadata
from typing import Any

import numpy as np

from tipover.core.identification.pipeline import IdentificationResult
from tipover.core.identification.sensor import WRENCH_COLUMNS

TOOL = "tipover-review"


def tool_version() -> str:
    try:
        return metadata.version(TOOL)
    except metadata.PackageNotFoundError:
        return "unknown"


def estimated_names(res: IdentificationResult) -> list[str]:
    """Grouped names whose value came from the fit (rows of L that are not zero)."""
    rows = np.flatnonzero(np.abs(res.model.L).sum(axis=1) > 0)
    return [res.model.grouping.names[i] for i in rows]


def provenance(res: IdentificationResult) -> dict[str, Any]:
    est, opts = res.estimate, res.options
    logs = [
        {
            "role": "offset",
            "file": res.offset["source"],
            "sha256": res.offset["sha256"],
            "samples": res.offset["samples"],
        }
    ]
    logs += [
        {
            "role": lr.role,
            "file": lr.processed.source,
            "sha256": lr.sha256,
            "samples": lr.processed.info["samples"],
        }
        for lr in res.logs
    ]
    proc = res.logs[0].processed.info
    out: dict[str, Any] = {
        "method": "identified from force-torque logs (tipover identify, thesis ch. 4)",
        "model": res.model.kind,
        "estimator": ("bound-constrained " if est.physical else "") + "weighted least squares",
        "weights": f"1 / sigma per wrench component, sigma from the {est.noise_source}",
        "prior": {"name": res.prior.name, "form": res.prior.form},
        "logs": logs,
        "settings": {
            "sample_rate_hz": proc["sample_rate_hz"],
            "cutoff_hz": proc["cutoff_hz"],
            "cutoff_rule": proc["cutoff_rule"],
            "period_s": proc.get("period_s"),
            "periods_averaged": proc.get("periods"),
            "physical": est.physical,
            "sensor": opts.sensor.to_dict(),
        },
        "noise_std": dict(zip(WRENCH_COLUMNS, est.sigma_s.tolist(), strict=True)),
        "condition_number": est.cond,
        "condition_number_unit_columns": est.cond_scaled,
        "chi2_dof": est.chi2_dof,
        "rmse_after": res.logs[0].rmse["after"],
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "tool": {"name": TOOL, "version": tool_version()},
    }
    if res.model.kind == "ext":
        out["kappa_ext"] = {
            n: {"value": float(v), "std": float(s)}
            for n, v, s in zip(est.names, est.theta, est.std, strict=True)
        }
    return out


def params_document(res: IdentificationResult, name: str | None = None) -> dict[str, Any]:
    """The parameter document of the result (JSON-ready)."""
    g = res.model.grouping
    names = estimated_names(res)
    idx = [g.names.index(n) for n in names]
    C = res.cov_kappa[np.ix_(idx, idx)]
    C = 0.5 * (C + C.T)
    doc: dict[str, Any] = {
        "name": name or f"identified from {res.logs[0].processed.source}",
        "label": f"identified ({res.model.kind} model) from {res.logs[0].processed.source}",
    }
    if g.kind == "table-3.4":
        doc |= {"format": "wrench", "values": dict(zip(g.names, map(float, res.kappa), strict=True))}
    else:
        doc |= {"format": "standard", "links": g.std_equivalent(res.kappa, res.prior.p_std).tolist()}
    doc |= {
        "std": {n: float(np.sqrt(max(C[i, i], 0.0))) for i, n in enumerate(names)},
        "covariance": {"names": names, "matrix": C.tolist()},
        "provenance": provenance(res),
    }
    return doc
