"""Derivatives of sampled signals: Lagrange finite differences on the actual sample times.

:func:`differentiate` fits, at each sample, the polynomial through the ``STENCIL_POINTS`` (5)
nearest samples (centred inside, one-sided at the ends) and differentiates it once or twice;
exact (to rounding) for polynomials up to degree 4, on non-uniform times too.

The weights of node c of a stencil with node offsets x_j from the evaluation point (x_c = 0)
are those of the Lagrange basis: for k != c, ``L_k(xi) = xi prod_{j != k, c} (xi - x_j) /
(x_k prod_{j != k, c} (x_k - x_j))``, so L_k'(0) and L_k''(0) / 2 are the constant and linear
coefficients of the product over j divided by the denominator; node c's weights make each set
sum to zero (the exact derivative of a constant).  Computed per sample, compiled
(core/native/derivatives.c ``tipover_differentiate``, on threads: :mod:`core.engine`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from tipover.core.engine import f64, ptr, run

STENCIL_POINTS = 5
"""Samples per finite-difference stencil (fewer if the trajectory is shorter)."""


def differentiate(t: np.ndarray, y: np.ndarray, *, order: Literal[1, 2] = 1) -> np.ndarray:
    """Derivative of samples y(t) by Lagrange finite differences on the actual sample times.

    Each sample's derivative is that of the polynomial through the ``STENCIL_POINTS`` (5)
    nearest samples: centred (i-2..i+2) inside, shifted one-sided stencils at the first and
    last two samples, fewer points if there are fewer samples. Both orders use the weights of
    that same polynomial, so both are exact (to rounding) for polynomials of degree <= 4.

    Parameters
    ----------
    t : (N,) strictly increasing sample times, s.
    y : (N,) or (N, n) sampled values.
    order : 1 for dy/dt, 2 for d²y/dt².

    Returns
    -------
    np.ndarray
        same shape as y: dy/dt in [y]/s or d²y/dt² in [y]/s².

    Raises
    ------
    ValueError
        if the shapes disagree, ``order`` is not 1 or 2, or N < order + 1.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.ndim != 1 or y.ndim not in (1, 2) or y.shape[0] != t.shape[0]:
        raise ValueError(f"need t of shape (N,) and y of shape (N,) or (N, n), got {t.shape}, {y.shape}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, not {order!r}")
    if t.shape[0] < order + 1:
        raise ValueError(f"an order-{order} derivative needs at least {order + 1} samples")
    first, second = stencil_derivatives(t, y, first=order == 1, second=order == 2)
    out = first if order == 1 else second
    assert out is not None
    return out


def stencil_points(n: int) -> int:
    """Points of the stencils of an n-sample signal."""
    return min(STENCIL_POINTS, n)


def stencil_derivatives(
    t: np.ndarray, y: np.ndarray, *, first: bool = True, second: bool = True
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """dy/dt and d²y/dt² of y (N,) or (N, n) at the times t (N,) s (strictly increasing, N >= 2),
    each of y's shape or None where not asked for: the weights of one polynomial per sample
    (:func:`differentiate`), both orders in one pass."""
    t = f64(t)
    N = t.shape[0]
    y2 = f64(np.asarray(y, dtype=np.float64).reshape(N, -1))
    d1 = np.empty_like(y2) if first else None
    d2 = np.empty_like(y2) if second else None
    p1 = ptr(d1) if d1 is not None else None
    p2 = ptr(d2) if d2 is not None else None
    run("tipover_differentiate", N, lambda lo, hi: (lo, hi, N, y2.shape[1], ptr(t), ptr(y2), p1, p2))
    shape = np.shape(y)
    return (None if d1 is None else d1.reshape(shape)), (None if d2 is None else d2.reshape(shape))
