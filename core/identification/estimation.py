"""Weighted least squares for ``f_meas_s = X_s_0 W (c + L theta) + noise`` (thesis 3.60, 3.71).

Rows are weighted by 1 / sigma of their wrench component and sample (the estimated noise;
the thesis used identity).  The stacked weighted regressor ``[A | y]`` is reduced chunk by
chunk to its triangular QR factor, so a log of any length needs memory for one chunk only:
``theta = R^-1 z``, ``Cov theta = (R^T R)^-1`` (exact for white noise of the stated sigma),
``cond = cond(R) = cond(A)``.

A rank-deficient regressor is refused, naming the parameters the log does not excite: the
ones that take part in the null space of the column-scaled regressor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import lsq_linear

from tipover.core.errors import InputError
from tipover.core.identification.models import ParameterModel
from tipover.core.identification.processing import ProcessedLog
from tipover.core.identification.sensor import SensorSpec
from tipover.core.mechanics.dynamics import base_wrench, regressor_std
from tipover.core.model.system import RobotSystem
from tipover.core.parameters.grouping import Grouping

CHUNK = 2048
"""Samples per regressor chunk (2048 x 6 x 60 doubles for the standard regressor)."""
RANK_TOL = 1e-9
"""Singular values below RANK_TOL x the largest (column-scaled regressor) count as zero."""
NULL_SHARE = 0.1
"""A parameter is named as unexcited when its share of the null space exceeds this."""
CHI2_WARN = 1.5
"""chi^2 / dof above this: the model does not explain the data to the noise level."""


def simulate_s(
    system: RobotSystem,
    sensor: SensorSpec,
    grouping: Grouping,
    kappa: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
) -> np.ndarray:
    """Simulated base wrench in S_s (K, 6), N and N m, for grouped parameters kappa (r,)."""
    f_base_0 = base_wrench(system, grouping.std_equivalent(kappa), q, qd, qdd)
    return f_base_0 @ sensor.X_s_0.T


@dataclass(frozen=True, eq=False)
class Estimate:
    """theta (k,), cov (k, k) and std (k,) in SI units (noise and offset uncertainty);
    at_bound (k,) bool (physical fit);
    cond / cond_scaled : condition number of the weighted regressor, as is and with unit
    columns; chi2_dof : weighted SSE / (6 K - k); sigma_s (6,) the noise used for the weights."""

    names: tuple[str, ...]
    theta: np.ndarray
    cov: np.ndarray
    at_bound: np.ndarray
    physical: bool
    cond: float
    cond_scaled: float
    chi2_dof: float
    dof: int
    sigma_s: np.ndarray
    noise_source: str
    covariance_scaled: bool

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))


def _triangular(
    system: RobotSystem, sensor: SensorSpec, model: ParameterModel, proc: ProcessedLog, std_s: np.ndarray
) -> tuple[np.ndarray, int, np.ndarray]:
    """R (k + 1, k + 1) of the weighted [A | y] over the usable samples, the row count, and
    Q (k, 6) = sum_i A_i^T W_i, the response of the normal equations to a constant wrench."""
    k = len(model.names)
    use = np.flatnonzero(proc.usable)
    y_all = proc.f_meas_s - simulate_s(system, sensor, model.grouping, model.c, proc.q, proc.qd, proc.qdd)
    GL = model.grouping.G_pinv @ model.L  # (10 n, k)
    R = np.zeros((0, k + 1))
    Q = np.zeros((k, 6))
    for start in range(0, use.size, CHUNK):
        i = use[start : start + CHUNK]
        Y = regressor_std(system, proc.q[i], proc.qd[i], proc.qdd[i]) @ GL  # (c, 6, k) in S_0
        A = np.einsum("ab,cbk->cak", sensor.X_s_0, Y)
        w = 1.0 / std_s[i]  # (c, 6)
        block = np.concatenate([A * w[:, :, None], (y_all[i] * w)[:, :, None]], axis=2).reshape(-1, k + 1)
        R = np.asarray(np.linalg.qr(np.vstack([R, block]), mode="r"))  # mode "r": R alone
        Q += np.einsum("cak,ca->ka", A, w**2)
    if R.shape[0] < k + 1:
        raise InputError(f"too short: {use.size} usable samples for {k} parameters", source=proc.source)
    return R[: k + 1], 6 * use.size, Q


def check_rank(R: np.ndarray, names: tuple[str, ...], proc: ProcessedLog) -> tuple[float, float]:
    """(cond, cond_scaled) of the regressor factor R (k, k); InputError naming unexcited parameters."""
    norms = np.linalg.norm(R, axis=0)
    still = proc.info.get("still_joints") or []
    cause = f"; joint(s) {', '.join(map(str, still))} stand still" if still else ""
    zero = [n for n, v in zip(names, norms, strict=True) if not v > RANK_TOL * norms.max()]
    if zero:
        raise InputError(
            f"regressor is rank-deficient: {', '.join(zero)} not excited at all by this log{cause}",
            source=proc.source,
            hint="use an excitation that moves every joint (e.g. a Fourier trajectory)",
        )
    _, s, Vt = np.linalg.svd(R / norms)
    rank = int((s > RANK_TOL * s[0]).sum())
    if rank < len(names):
        share = np.sqrt((Vt[rank:] ** 2).sum(axis=0))
        order = np.argsort(-share)
        named = [names[j] for j in order if share[j] > NULL_SHARE]
        raise InputError(
            f"regressor is rank-deficient (rank {rank} of {len(names)}): the log does not excite "
            f"{', '.join(named)} separately{cause}",
            source=proc.source,
            hint="use an excitation that moves every joint (e.g. a Fourier trajectory)",
        )
    return float(np.linalg.cond(R)), float(s[0] / s[-1])


def estimate(
    system: RobotSystem,
    sensor: SensorSpec,
    model: ParameterModel,
    proc: ProcessedLog,
    *,
    physical: bool = False,
    offset_var_s: np.ndarray | None = None,
) -> Estimate:
    """Weighted (and optionally bound-constrained) least squares on one processed log.

    offset_var_s : (6,) variance of the subtracted mean offset, N^2 and (N m)^2: the same
    error in every sample, so it does not average out; its effect ``N^-1 Q diag(v) Q^T N^-1``
    is added to the covariance.
    """
    k = len(model.names)
    if proc.noise_std_s is not None:
        sigma, source = proc.noise_std_s, "scatter between periods"
        std_s = proc.sample_std()
    else:  # first an unweighted fit, then sigma per component from its residuals (M = N - r)
        R0, _, _ = _triangular(system, sensor, model, proc, np.ones_like(proc.f_meas_s))
        check_rank(R0[:k, :k], model.names, proc)
        theta0 = solve_triangular(R0[:k, :k], R0[:k, k])
        use = proc.usable
        res = proc.f_meas_s[use] - simulate_s(
            system, sensor, model.grouping, model.kappa(theta0), proc.q[use], proc.qd[use], proc.qdd[use]
        )
        sigma = np.sqrt((res**2).sum(axis=0) / max(int(use.sum()) - k, 1))
        std_s, source = np.broadcast_to(sigma, proc.f_meas_s.shape), "residuals of an unweighted fit"
    assert std_s is not None
    R, rows, Q = _triangular(system, sensor, model, proc, std_s)
    Ra, z = R[:k, :k], R[:k, k]
    cond, cond_scaled = check_rank(Ra, model.names, proc)
    at_bound = np.zeros(k, dtype=bool)
    if physical:
        norms = np.linalg.norm(Ra, axis=0)
        sol = lsq_linear(Ra / norms, z, bounds=(model.lower * norms, model.upper * norms), method="bvls")
        theta = sol.x / norms
        at_bound = np.isclose(theta, model.lower, rtol=0, atol=1e-12) | np.isclose(
            theta, model.upper, rtol=0, atol=1e-12
        )
    else:
        theta = solve_triangular(Ra, z)
    free = ~at_bound
    cov = np.zeros((k, k))
    N = Ra.T @ Ra
    Ninv = np.linalg.inv(N[np.ix_(free, free)])
    cov[np.ix_(free, free)] = Ninv
    sse = float(np.sum((Ra @ theta - z) ** 2) + R[k, k] ** 2)
    dof = rows - int(free.sum())
    chi2 = sse / dof
    scaled = chi2 > CHI2_WARN
    if scaled:
        cov = cov * chi2
    if offset_var_s is not None:
        B = Ninv @ Q[free]
        cov[np.ix_(free, free)] += B @ (np.asarray(offset_var_s)[:, None] * B.T)
    return Estimate(
        model.names, theta, cov, at_bound, physical, cond, cond_scaled, chi2, dof, sigma, source, scaled
    )
