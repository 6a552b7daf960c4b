"""What is estimated: an affine map from the estimated parameters theta to the wrench set.

``kappa_f = c + L @ theta`` (r grouped wrench parameters of the system's grouping), so the
measured base wrench is ``X_s_0 W(q, qd, qdd) (c + L theta)`` and the fit is linear in theta.

- ``full``: every minimal wrench parameter (41 of Table 3.4 for the Roberta, the numeric
  minimal set for other arms); c = 0, L = I.
- ``ext``: the thesis's kappa_ext (3.68) on top of a known kappa (Table 3.3, rotor inertias
  J_d1 / J_d2 inside JzzR1 / JzzR2): c = kappa_f* (entries 1, 2, 4, 5, 6 zero, 3.61), and
  JzzR1 = kappa_JzzR1 - J_d1, JzzR2 = kappa_JzzR2 - J_d2 (SPEC §3), so
  ``W_ext = [-W^3, -W^11, W^1, W^2, W^4, W^5, W^6]`` (3.64, 3.70).

Physical bounds (the ``physical`` option): a grouped parameter that is a non-negative
combination of masses and diagonal inertias only (mR, JzzR1, JzzR2, JzzR4, JzzR5, JzzR6 for the
Roberta) is >= 0; in ``ext`` the rotor inertias J_d1, J_d2 are >= 0 too.  Nothing else is
enforced (products of inertia, first moments and inertia differences may take any sign).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tipover.core.errors import InputError
from tipover.core.parameters.grouping import Grouping
from tipover.core.parameters.parameter_set import ParameterSet

EXT_NAMES = ("Jd1", "Jd2", "JxzR1", "JyzR1", "msxR1", "msR", "mR")
_EXT_COLUMNS = {
    "Jd1": ("JzzR1", -1.0),
    "Jd2": ("JzzR2", -1.0),
    "JxzR1": ("JxzR1", 1.0),
    "JyzR1": ("JyzR1", 1.0),
    "msxR1": ("msxR1", 1.0),
    "msR": ("msR", 1.0),
    "mR": ("mR", 1.0),
}
_POSITIVE_KINDS = ("Jxx", "Jyy", "Jzz", "m")


@dataclass(frozen=True, eq=False)
class ParameterModel:
    """kappa_f = c + L theta.

    kind : "full" or "ext"; names : (k,) estimated names; c : (r,), L : (r, k);
    before : (r,) the wrench set whose simulation is the "before" of the report;
    prior_theta : (k,) theta of the prior (for the report); lower, upper : (k,) bounds of the
    physically consistent fit; grouping : the system's grouping.
    """

    kind: str
    names: tuple[str, ...]
    c: np.ndarray
    L: np.ndarray
    before: np.ndarray
    prior_theta: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    grouping: Grouping

    def kappa(self, theta: np.ndarray) -> np.ndarray:
        """(r,) wrench parameters for theta (k,)."""
        return self.c + self.L @ theta

    def unphysical(self, theta: np.ndarray) -> list[str]:
        """Messages for every bound theta breaks (or the wrench set it gives breaks)."""
        out = []
        for name, v, lo, hi in zip(self.names, theta, self.lower, self.upper, strict=True):
            if v < lo:
                out.append(f"{name} = {v:.4g} < {lo:.4g} is unphysical")
            elif v > hi:
                out.append(f"{name} = {v:.4g} > {hi:.4g} is unphysical (makes a clean inertia negative)")
        return out


def positive_rows(grouping: Grouping) -> np.ndarray:
    """(r,) bool: grouped parameters that are non-negative sums of masses and diagonal inertias."""
    n = grouping.G.shape[1] // 10
    kinds = np.array(["Jxx", "Jxy", "Jxz", "Jyy", "Jyz", "Jzz", "msx", "msy", "msz", "m"] * n)
    allowed = np.isin(kinds, _POSITIVE_KINDS)
    G = grouping.G
    nz = np.abs(G) > 1e-12
    return (nz.any(axis=1)) & ~(nz & ~allowed).any(axis=1) & ~(nz & (G < 0)).any(axis=1)


def full_model(prior: ParameterSet) -> ParameterModel:
    g = prior.grouping
    r = len(g.names)
    lower = np.where(positive_rows(g), 0.0, -np.inf)
    return ParameterModel(
        "full",
        g.names,
        np.zeros(r),
        np.eye(r),
        prior.p_grouped.copy(),
        prior.p_grouped.copy(),
        lower,
        np.full(r, np.inf),
        g,
    )


def known_kappa(prior: ParameterSet) -> np.ndarray:
    """(41,) the known kappa in wrench-name order, JzzR1 / JzzR2 with the rotor inertias inside.

    A thesis-form file gives it as its ``base`` block; any other form has no rotor inertia
    (its JzzR1 / JzzR2 are clean), so J_d1, J_d2 then estimate what those are off by.
    """
    kappa = prior.p_grouped.copy()
    if prior.form == "thesis":
        names = list(prior.grouping.names)
        for k in ("JzzR1", "JzzR2"):
            kappa[names.index(k)] = float(prior.given["base"][k])
    return kappa


def ext_model(prior: ParameterSet) -> ParameterModel:
    g = prior.grouping
    if g.kind != "table-3.4":
        raise InputError(
            "model 'ext' uses the named parameters of thesis Table 3.4, which do not apply to this arm",
            field="model",
            hint="use --model full",
        )
    names = list(g.names)
    kappa = known_kappa(prior)
    c = kappa.copy()
    for k in ("JxzR1", "JyzR1", "msxR1", "msR", "mR"):
        c[names.index(k)] = 0.0
    L = np.zeros((len(names), len(EXT_NAMES)))
    for j, e in enumerate(EXT_NAMES):
        col, sign = _EXT_COLUMNS[e]
        L[names.index(col), j] = sign
    prior_theta = np.array(
        [
            kappa[names.index("JzzR1")] - prior.p_grouped[names.index("JzzR1")],
            kappa[names.index("JzzR2")] - prior.p_grouped[names.index("JzzR2")],
            *(prior.p_grouped[names.index(k)] for k in ("JxzR1", "JyzR1", "msxR1", "msR", "mR")),
        ]
    )
    lower = np.array([0.0, 0.0, -np.inf, -np.inf, -np.inf, -np.inf, 0.0])
    upper = np.array([c[names.index("JzzR1")], c[names.index("JzzR2")], *[np.inf] * 5])
    return ParameterModel("ext", tuple(EXT_NAMES), c, L, c.copy(), prior_theta, lower, upper, g)


def make_model(kind: str, prior: ParameterSet) -> ParameterModel:
    if kind == "full":
        return full_model(prior)
    if kind == "ext":
        return ext_model(prior)
    raise InputError(f"unknown model {kind!r}", field="model", hint="ext or full")
