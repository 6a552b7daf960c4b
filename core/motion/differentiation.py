"""Derivatives of sampled signals: Lagrange finite differences on the actual sample times.

:func:`differentiate` fits, at each sample, the polynomial through the ``STENCIL_POINTS`` (5)
nearest samples (centred inside, one-sided at the ends) and differentiates it once or twice;
exact (to rounding) for polynomials up to degree 4, on non-uniform times too.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

STENCIL_POINTS = 5
"""Samples per finite-difference stencil (fewer if the trajectory is shorter)."""

_WEIGHT_BLOCK = 1 << 14
"""Samples per block of stencil-weight computation (keeps the temporaries in cache)."""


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
    first, second = _stencil_weights(t)
    return _apply_stencil(first if order == 1 else second, y)


def _stencil_weights(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First- and second-derivative weights of every sample over its stencil.

    Parameters
    ----------
    t : (N,) strictly increasing times, N >= 2.

    Returns
    -------
    first, second : (m, N) each, m = min(5, N). Sample i's derivative is
        ``sum_k w[k, i] * y[s_i + k]`` with stencil start ``s_i = clip(i - m // 2, 0, N - m)``.
    """
    n = t.shape[0]
    m = min(STENCIL_POINTS, n)
    h = m // 2
    inner = n - m + 1  # samples h .. h + inner - 1 have a centred stencil
    first = np.empty((m, n))
    second = np.empty((m, n))
    for lo in range(0, inner, _WEIGHT_BLOCK):  # blocks of centred stencils, vectorised within
        hi = min(lo + _WEIGHT_BLOCK, inner)
        offsets = np.stack([t[lo + k : hi + k] - t[lo + h : hi + h] for k in range(m)])
        first[:, h + lo : h + hi], second[:, h + lo : h + hi] = _node_weights(offsets, h)
    for c in range(m):  # the first/last samples: evaluation node c of the first/last stencil
        if c == h:
            continue
        window = t[:m] if c < h else t[n - m :]
        i = c if c < h else n - m + c
        first[:, i : i + 1], second[:, i : i + 1] = _node_weights((window - window[c])[:, None], c)
    return first, second


def _node_weights(x: np.ndarray, c: int) -> tuple[np.ndarray, np.ndarray]:
    """Lagrange derivative weights at stencil node c, for K stencils at once.

    Parameters
    ----------
    x : (m, K) node offsets from the evaluation point; ``x[c] == 0``, others distinct, non-zero.
    c : index of the evaluation node.

    Returns
    -------
    first, second : (m, K) weights L_k'(0) and L_k''(0) of the Lagrange basis polynomials.

    Notes
    -----
    For k != c, ``L_k(ξ) = ξ · Π_{j≠k,c} (ξ - x_j) / (x_k · Π_{j≠k,c} (x_k - x_j))``, so
    L_k'(0) and L_k''(0)/2 are the constant and linear coefficients of the product over j
    divided by the denominator. The weights of node c make each set sum to zero (exact
    derivative of a constant).
    """
    m = x.shape[0]
    others = [j for j in range(m) if j != c]
    first = np.empty_like(x)
    second = np.empty_like(x)
    for k in others:
        p0: np.ndarray | float = 1.0  # constant and linear coefficients of Π_{j≠k,c} (ξ - x_j)
        p1: np.ndarray | float = 0.0
        denominator = x[k].copy()
        for j in others:
            if j != k:
                p0, p1 = -x[j] * p0, p0 - x[j] * p1
                denominator *= x[k] - x[j]
        first[k] = p0 / denominator
        second[k] = 2.0 * p1 / denominator
    first[c] = -first[others].sum(axis=0)
    second[c] = -second[others].sum(axis=0)
    return first, second


def _apply_stencil(weights: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``out[i] = sum_k weights[k, i] * y[s_i + k]`` (see :func:`_stencil_weights`).

    Parameters
    ----------
    weights : (m, N) stencil weights.
    y : (N,) or (N, n) samples.

    Returns
    -------
    np.ndarray
        same shape as y.
    """
    m, n = weights.shape
    h = m // 2
    inner = n - m + 1
    y2 = y.reshape(n, -1)
    out = np.empty_like(y2)
    windows = sliding_window_view(y2, m, axis=0)  # (inner, n_cols, m)
    out[h : h + inner] = np.einsum("ki,ijk->ij", weights[:, h : h + inner], windows)
    out[:h] = np.einsum("ki,kj->ij", weights[:, :h], y2[:m])
    out[h + inner :] = np.einsum("ki,kj->ij", weights[:, h + inner :], y2[n - m :])
    return out.reshape(y.shape)
