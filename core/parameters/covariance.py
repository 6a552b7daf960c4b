"""Parameter spreads of a parameter file: the ``std`` and ``covariance`` keys (SPEC §3).

Beside its values, a parameter file of any form may carry::

    "std": {"mR": 0.2, "msxR2": 0.01, "msz1": 0.1, ...},           one sigma per name
    "covariance": {"names": ["JzzR1", "msR"], "matrix": [[...], [...]]}

Names are grouped wrench parameters of the set's grouping (Table 3.4: ``JxzR1 .. msyR6``) or
standard ones (``Jxx1 .. m6``, SPEC §2 order), SI units.  A name in both keys must agree
(``std**2`` equal to its covariance diagonal to ``DUPLICATE_RTOL``, as an identification report
writes them): it is then counted once; a disagreement is an error.  The spreads are
independent of each other unless the covariance couples them.  When the set's standard
parameters were not given (wrench or thesis form), msz1 comes from the reference
model: it gets the stated default spread ``MSZ1_DEFAULT_REL`` x |msz1| and is listed as
assumed.  (A fixed-base wrench does not depend on msz1, so on a standing platform that spread
has no effect; it matters once the platform moves.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tipover.core.errors import InputError
from tipover.core.parameters.grouping import Grouping, std_names

UNCERTAINTY_KEYS = ("std", "covariance")
"""Keys of a parameter file that carry spreads."""
MSZ1_DEFAULT_REL = 0.5
"""Assumed relative spread (1 sigma) of msz1 when it is not given: 50 % of its value."""
_SYMMETRY_TOL = 1e-9
_PSD_TOL = 1e-9
DUPLICATE_RTOL = 1e-6
"""Relative agreement of std^2 with the covariance diagonal for a name given in both."""


@dataclass(frozen=True, eq=False)
class ParameterCovariance:
    """Covariance of k named parameters and their directions in standard-parameter space.

    names : (k,) names; directions : (k, n, 10) change of p_std per unit of each name;
    matrix : (k, k) covariance, SI units squared; assumed : names with a default spread.
    """

    names: tuple[str, ...]
    directions: np.ndarray
    matrix: np.ndarray
    assumed: tuple[str, ...] = ()

    def std_covariance(self) -> np.ndarray:
        """(10 n, 10 n) covariance of the standard parameters, ``D C D^T``, SI units squared."""
        D = self.directions.reshape(len(self.names), -1).T
        return D @ self.matrix @ D.T


def _number(v: Any, source: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise InputError(f"expected a finite number, got {v!r}", source=source, field=where)
    return float(v)


def _direction(name: str, grouping: Grouping, source: str, where: str) -> np.ndarray:
    grouped = grouping.names
    n = grouping.G.shape[1] // 10
    if name in grouped:
        return grouping.G_pinv[:, grouped.index(name)].reshape(n, 10)
    standard = std_names(n)
    if name in standard:
        d = np.zeros(10 * n)
        d[standard.index(name)] = 1.0
        return d.reshape(n, 10)
    raise InputError(
        f"unknown parameter name {name!r}",
        source=source,
        field=where,
        hint=f"use a grouped name ({grouped[0]} .. {grouped[-1]}) or a standard one "
        f"({standard[0]} .. {standard[-1]})",
    )


def _covariance_block(obj: Any, source: str) -> tuple[list[str], np.ndarray]:
    if not isinstance(obj, dict) or set(obj) != {"names", "matrix"}:
        raise InputError(
            "covariance must be an object with exactly the keys 'names' and 'matrix'",
            source=source,
            field="covariance",
        )
    names = obj["names"]
    if not isinstance(names, list) or not all(isinstance(x, str) for x in names) or not names:
        raise InputError(
            "covariance.names must be a non-empty list of names", source=source, field="covariance.names"
        )
    if len(set(names)) != len(names):
        raise InputError("covariance.names has duplicates", source=source, field="covariance.names")
    k = len(names)
    rows = obj["matrix"]
    if (
        not isinstance(rows, list)
        or len(rows) != k
        or not all(isinstance(r, list) and len(r) == k for r in rows)
    ):
        raise InputError(
            f"covariance.matrix must be {k} x {k} (one row and column per name)",
            source=source,
            field="covariance.matrix",
        )
    C = np.array(
        [
            [_number(v, source, f"covariance.matrix[{i}][{j}]") for j, v in enumerate(r)]
            for i, r in enumerate(rows)
        ]
    )
    scale = max(float(np.abs(C).max()), 1e-300)
    if np.abs(C - C.T).max() > _SYMMETRY_TOL * scale:
        i, j = np.unravel_index(np.argmax(np.abs(C - C.T)), C.shape)
        raise InputError(
            "covariance.matrix is not symmetric",
            source=source,
            field=f"covariance.matrix[{i}][{j}]",
            hint=f"entry [{j}][{i}] differs",
        )
    lam = np.linalg.eigvalsh(0.5 * (C + C.T))
    if lam.min() < -_PSD_TOL * scale:
        raise InputError(
            f"covariance.matrix is not positive semi-definite (eigenvalue {lam.min():.3g})",
            source=source,
            field="covariance.matrix",
        )
    return names, 0.5 * (C + C.T)


def parameter_uncertainty(
    data: dict[str, Any],
    grouping: Grouping,
    msz1: float,
    std_is_given: bool,
    *,
    source: str = "parameters",
) -> ParameterCovariance | None:
    """The ``std`` / ``covariance`` keys of a parameter document; None when it has neither.

    msz1 : kg m, link 1's value (its assumed spread when ``std_is_given`` is False).
    """
    if data.get("std") is None and data.get("covariance") is None:
        return None
    std = data.get("std") or {}
    if not isinstance(std, dict):
        raise InputError("std must be an object {name: sigma}", source=source, field="std")
    names: list[str] = []
    fields: list[str] = []  # where each name was given, for error messages
    blocks: list[np.ndarray] = []
    diagonal: dict[str, float] = {}
    if data.get("covariance") is not None:
        cov_names, C = _covariance_block(data["covariance"], source)
        diagonal = dict(zip(cov_names, np.diag(C), strict=True))
        names += cov_names
        fields += [f"covariance.names[{i}]" for i in range(len(cov_names))]
        blocks.append(C)
    for name, v in std.items():
        sigma = _number(v, source, f"std.{name}")
        if sigma < 0:
            raise InputError(f"standard deviation {sigma} is negative", source=source, field=f"std.{name}")
        if name in diagonal:
            if not math.isclose(sigma**2, diagonal[name], rel_tol=DUPLICATE_RTOL, abs_tol=0.0):
                raise InputError(
                    f"{name!r} has std {sigma:.6g} but variance {diagonal[name]:.6g} on the covariance "
                    f"diagonal (std^2 = {sigma**2:.6g})",
                    source=source,
                    field=f"std.{name}",
                    hint="give its variance on the covariance diagonal only, or a matching std",
                )
            continue  # the covariance already carries it
        names.append(name)
        fields.append(f"std.{name}")
        blocks.append(np.array([[sigma**2]]))
    assumed: list[str] = []
    if not std_is_given and "msz1" not in names and msz1 != 0.0:
        names.append("msz1")
        fields.append("msz1 (assumed)")
        blocks.append(np.array([[(MSZ1_DEFAULT_REL * msz1) ** 2]]))
        assumed.append("msz1")
    if not names:
        return None
    directions = np.stack([_direction(n, grouping, source, f) for n, f in zip(names, fields, strict=True)])
    k = len(names)
    matrix = np.zeros((k, k))
    i = 0
    for b in blocks:
        matrix[i : i + len(b), i : i + len(b)] = b
        i += len(b)
    return ParameterCovariance(tuple(names), directions, matrix, tuple(assumed))
