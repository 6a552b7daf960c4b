"""The identification pipeline of thesis ch. 4, end to end: logs in, a parameter set out.

1. offset: mean of the unloaded recording, subtracted from every reading (4.1);
2. each log: grid, gaps, saturation, filtering, period averaging (:mod:`.processing`);
3. the first log identifies: ``f_meas_s = X_s_0 W (c + L theta)`` by weighted least squares
   (:mod:`.models`, :mod:`.estimation`);
4. every log (the others are cross-validation, thesis 4.6) gets the RMSE per component
   before (the prior, or kappa_f* for ``ext``) and after, ``RMSE = sqrt(SSE / M)`` (3.45-3.47,
   4.6-4.7) on all raw samples, with ``M = N - r`` on the identification log and ``M = N``
   on the others (no parameter was fitted to them).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tipover.core.identification.estimation import CHI2_WARN, Estimate, estimate, simulate_s
from tipover.core.identification.logs import ForceLog
from tipover.core.identification.models import ParameterModel, make_model
from tipover.core.identification.processing import ProcessedLog, ProcessingOptions, offset_mean, process_log
from tipover.core.identification.sensor import WRENCH_COLUMNS, SensorSpec
from tipover.core.model.system import RobotSystem
from tipover.core.parameters.parameter_set import ParameterSet

COND_WARN = 1e4
"""Column-scaled condition number above which the excitation is called poor."""


@dataclass(frozen=True)
class IdentifyOptions:
    """model : "ext", "full" or "auto" (ext where thesis Table 3.4 applies, else full);
    physical : bound-constrained fit (:mod:`.models` says what is enforced);
    processing : for the identification log (cross-validation logs: same cut-off, no period)."""

    model: str = "auto"
    physical: bool = False
    processing: ProcessingOptions = field(default_factory=ProcessingOptions)
    sensor: SensorSpec = field(default_factory=SensorSpec)


@dataclass(frozen=True, eq=False)
class LogResult:
    """One log: processed signals, simulated wrench before / after on the processed samples
    (K, 6) in S_s, and the RMSE table."""

    role: str
    sha256: str
    processed: ProcessedLog
    f_before_s: np.ndarray
    f_after_s: np.ndarray
    rmse: dict[str, Any]


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """kappa (r,) the identified wrench parameters, cov_kappa (r, r); names = grouping names."""

    system: RobotSystem
    prior: ParameterSet
    model: ParameterModel
    estimate: Estimate
    kappa: np.ndarray
    cov_kappa: np.ndarray
    logs: list[LogResult]
    offset: dict[str, Any]
    warnings: list[str]
    options: IdentifyOptions


def rmse_table(proc: ProcessedLog, f_before_s: np.ndarray, f_after_s: np.ndarray, r: int) -> dict[str, Any]:
    """RMSE per component (thesis 4.6-4.7) on every usable raw sample, M = N - r."""
    use = proc.index >= 0
    meas = proc.f_raw_meas_s[use]
    N = int(use.sum())
    M = N - r
    out: dict[str, Any] = {"N": N, "r": r, "M": M}
    for label, sim in (("before", f_before_s), ("after", f_after_s)):
        eps = meas - sim[proc.index[use]]
        out[label] = dict(zip(WRENCH_COLUMNS, np.sqrt((eps**2).sum(axis=0) / M).tolist(), strict=True))
    if proc.noise_std_s is not None:
        out["noise"] = dict(zip(WRENCH_COLUMNS, proc.noise_std_s.tolist(), strict=True))
    return out


def identify(
    system: RobotSystem,
    prior: ParameterSet,
    offset: ForceLog,
    logs: Sequence[ForceLog],
    options: IdentifyOptions = IdentifyOptions(),
) -> IdentificationResult:
    """Identify from ``logs[0]``, cross-validate on the rest."""
    kind = options.model
    if kind == "auto":
        kind = "ext" if prior.grouping.kind == "table-3.4" else "full"
    model = make_model(kind, prior)
    sensor = options.sensor
    offset_s, offset_std, offset_info = offset_mean(offset, sensor)
    val_opts = replace(options.processing, period_s=None)
    procs = [
        process_log(lg, offset_s, sensor, options.processing if i == 0 else val_opts)
        for i, lg in enumerate(logs)
    ]
    est = estimate(
        system,
        sensor,
        model,
        procs[0],
        physical=options.physical,
        offset_var_s=offset_std**2 / offset.n_samples,
    )
    kappa = model.kappa(est.theta)
    cov_kappa = model.L @ est.cov @ model.L.T
    k = len(model.names)
    results = []
    for i, (lg, proc) in enumerate(zip(logs, procs, strict=True)):
        before = simulate_s(system, sensor, model.grouping, model.before, proc.q, proc.qd, proc.qdd)
        after = simulate_s(system, sensor, model.grouping, kappa, proc.q, proc.qd, proc.qdd)
        table = rmse_table(proc, before, after, k if i == 0 else 0)
        results.append(
            LogResult("identification" if i == 0 else "validation", lg.sha256, proc, before, after, table)
        )
    return IdentificationResult(
        system,
        prior,
        model,
        est,
        kappa,
        cov_kappa,
        results,
        offset_info,
        _warnings(model, est, procs, prior),
        options,
    )


def _warnings(
    model: ParameterModel, est: Estimate, procs: list[ProcessedLog], prior: ParameterSet
) -> list[str]:
    w: list[str] = []
    if not est.physical:
        w += [
            f"{m}; rerun with the physically consistent fit (--physical) to enforce the bounds"
            for m in model.unphysical(est.theta)
        ]
    else:
        w += [
            f"{n} is at its physical bound {v:g}"
            for n, v, b in zip(est.names, est.theta, est.at_bound, strict=True)
            if b
        ]
    if est.covariance_scaled:
        w.append(
            f"chi^2 / dof = {est.chi2_dof:.3g} > {CHI2_WARN:g}: the model does not explain the data to "
            "the noise level (unmodelled effects?); the covariance is scaled by it"
        )
    if est.cond_scaled > COND_WARN:
        w.append(
            f"poorly exciting log: condition number (unit columns) {est.cond_scaled:.3g} > {COND_WARN:g}"
        )
    for p in procs:
        d, s = p.info["dropped"], p.info["saturated"]
        if d["samples"]:
            w.append(
                f"{p.source}: {d['samples']} dropped sample(s) in {d['gaps']} gap(s), first after "
                f"t = {d['first'][0]['t_s']:.6g} s (line {d['first'][0]['line_after']}); masked"
            )
        if s["samples"]:
            f = s["first"]
            w.append(
                f"{p.source}: {s['samples']} saturated sample(s), first at t = {f['t_s']:.6g} s "
                f"(line {f['line']}, {', '.join(f['components'])}); masked"
            )
    w += list(prior.warnings)
    return w
