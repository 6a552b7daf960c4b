"""Grouping of standard parameters into base-wrench parameters: ``p_grouped = G @ p_std``.

Fixed-base base wrench is linear in the standard parameters but not in all of them
independently: ``Y_std = Y_grouped @ G`` exactly, with ``G`` (r, 10 n) of full row rank.

- :func:`table_3_4`: the thesis's 41 named wrench parameters (Table 3.4), symbolic in d3 and
  r4, for arms with the Roberta's joint structure (exactness checked, not assumed).
- :func:`numeric_grouping`: any MDH chain, by QR with column pivoting on stacked regressor
  samples (Gautier's numerical base parameters).

``grouping_for(system)`` picks the named table where it is exact, else the numeric one.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from tipover.core.mechanics.dynamics import STD_NAMES, regressor_std
from tipover.core.model.system import RobotSystem

WRENCH_NAMES_3_4 = (
    "JxzR1 JyzR1 JzzR1 msxR1 msR mR "
    "JxxR2 JxyR2 JxzR2 JyzR2 JzzR2 msxR2 msyR2 "
    "JxxR3 JxyR3 JxzR3 JyzR3 JzzR3 msxR3 msyR3 "
    "JxxR4 JxyR4 JxzR4 JyzR4 JzzR4 msxR4 msyR4 "
    "JxxR5 JxyR5 JxzR5 JyzR5 JzzR5 msxR5 msyR5 "
    "JxxR6 JxyR6 JxzR6 JyzR6 JzzR6 msxR6 msyR6"
).split()

EXACTNESS_TOL = 1e-9


def std_names(n_joints: int) -> list[str]:
    """Standard parameter names link by link: ``Jxx1 .. m1, Jxx2 .. m_n``."""
    return [f"{p}{i + 1}" for i in range(n_joints) for p in STD_NAMES]


@dataclass(frozen=True, eq=False)
class Grouping:
    """A linear map from standard to grouped parameters.

    names : (r,) grouped parameter names
    G : (r, 10 n) with ``p_grouped = G @ p_std``
    kind : "table-3.4" or "numeric"
    """

    names: tuple[str, ...]
    G: np.ndarray
    kind: str

    @cached_property
    def G_pinv(self) -> np.ndarray:
        """(10 n, r) Moore-Penrose inverse; ``Y_grouped = Y_std @ G_pinv``."""
        return np.linalg.pinv(self.G)

    def group(self, p_std: np.ndarray) -> np.ndarray:
        """(n, 10) or (10 n,) standard -> (r,) grouped."""
        return self.G @ np.asarray(p_std, dtype=float).ravel()

    def std_equivalent(self, p_grouped: np.ndarray, p_std_ref: np.ndarray | None = None) -> np.ndarray:
        """A standard set (n, 10) that groups to ``p_grouped`` exactly.

        With a reference ``p_std_ref`` the one nearest to it (so the quantities the grouping
        cannot see, e.g. msz1, keep the reference's values); else the minimum-norm one.
        """
        ref = np.zeros(self.G.shape[1]) if p_std_ref is None else np.asarray(p_std_ref, float).ravel()
        p = ref + self.G_pinv @ (np.asarray(p_grouped, dtype=float) - self.G @ ref)
        return p.reshape(-1, 10)

    def regressor(self, Y_std: np.ndarray) -> np.ndarray:
        """(N, 6, 10 n) standard regressor -> (N, 6, r) grouped regressor."""
        return Y_std @ self.G_pinv


def _random_regressor(system: RobotSystem, samples: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = system.n_joints
    q = rng.uniform(-np.pi, np.pi, (samples, n))
    qd, qdd = rng.normal(0, 2.0, (2, samples, n))
    return regressor_std(system, q, qd, qdd).reshape(samples * 6, 10 * system.n_bodies)


def exactness_residual(system: RobotSystem, grouping: Grouping, samples: int = 200, seed: int = 7) -> float:
    """``|Y_std (I - G+ G)| / |Y_std|`` (max-abs) on random samples: ~1e-14 when exact."""
    Y = _random_regressor(system, samples, seed)
    resid = Y - (Y @ grouping.G_pinv) @ grouping.G
    return float(np.abs(resid).max() / np.abs(Y).max())


def table_3_4(system: RobotSystem) -> Grouping:
    """Thesis Table 3.4 for a 6-joint arm, with d3 = dh[2].d and r4 = dh[3].r from the system.

    Entries 3 and 11 (JzzR1, JzzR2) are clean: no rotor inertia J_d1, J_d2.
    """
    if system.dh is None or system.n_joints != 6:
        raise ValueError("Table 3.4 is for 6-joint MDH arms")
    d3, r4 = float(system.dh[2, 1]), float(system.dh[3, 3])
    col = {name: j for j, name in enumerate(std_names(6))}
    m36 = {f"m{i}": d3**2 for i in (3, 4, 5, 6)}
    rows: dict[str, dict[str, float]] = {
        "JxzR1": {"Jxz1": 1},
        "JyzR1": {"Jyz1": 1},
        "JzzR1": {"Jyy2": 1, "Jyy3": 1, "Jzz1": 1, **m36},
        "msxR1": {"msx1": 1},
        "msR": {"msy1": 1, "msz2": -1, "msz3": -1},
        "mR": {f"m{i}": 1 for i in range(1, 7)},
        "JxxR2": {"Jxx2": 1, "Jyy2": -1, **{k: -v for k, v in m36.items()}},
        "JxyR2": {"Jxy2": 1},
        "JxzR2": {"Jxz2": 1, "msz3": -d3},
        "JyzR2": {"Jyz2": 1},
        "JzzR2": {"Jzz2": 1, **m36},
        "msxR2": {"msx2": 1, **{f"m{i}": d3 for i in (3, 4, 5, 6)}},
        "msyR2": {"msy2": 1},
        "JxxR3": {"Jxx3": 1, "Jyy3": -1, "Jyy4": 1, "msz4": 2 * r4, **{f"m{i}": r4**2 for i in (4, 5, 6)}},
        "JxyR3": {"Jxy3": 1},
        "JxzR3": {"Jxz3": 1},
        "JyzR3": {"Jyz3": 1},
        "JzzR3": {"Jyy4": 1, "Jzz3": 1, "msz4": 2 * r4, **{f"m{i}": r4**2 for i in (4, 5, 6)}},
        "msxR3": {"msx3": 1},
        "msyR3": {"msy3": 1, "msz4": -1, **{f"m{i}": -r4 for i in (4, 5, 6)}},
    }
    for i in (4, 5):
        rows |= {
            f"JxxR{i}": {f"Jxx{i}": 1, f"Jyy{i}": -1, f"Jyy{i + 1}": 1},
            f"JxyR{i}": {f"Jxy{i}": 1},
            f"JxzR{i}": {f"Jxz{i}": 1},
            f"JyzR{i}": {f"Jyz{i}": 1},
            f"JzzR{i}": {f"Jyy{i + 1}": 1, f"Jzz{i}": 1},
            f"msxR{i}": {f"msx{i}": 1},
            f"msyR{i}": {f"msy{i}": 1, f"msz{i + 1}": -1},
        }
    rows |= {
        "JxxR6": {"Jxx6": 1, "Jyy6": -1},
        "JxyR6": {"Jxy6": 1},
        "JxzR6": {"Jxz6": 1},
        "JyzR6": {"Jyz6": 1},
        "JzzR6": {"Jzz6": 1},
        "msxR6": {"msx6": 1},
        "msyR6": {"msy6": 1},
    }
    assert tuple(rows) == tuple(WRENCH_NAMES_3_4)
    G = np.zeros((len(rows), 60))
    for r, terms in enumerate(rows.values()):
        for name, coef in terms.items():
            G[r, col[name]] += coef
    return Grouping(tuple(rows), G, "table-3.4")


def numeric_grouping(system: RobotSystem, samples: int = 120, seed: int = 11) -> Grouping:
    """Minimal wrench parameters of any MDH arm by QR with column pivoting.

    The independent columns ``b`` of the stacked regressor are kept; each dependent column is
    ``Y_d = Y_b K``, so ``p_grouped = p_b + K p_d``.  Names say what each one groups, e.g.
    ``"Jzz1+Jyy2+0.1444*m3"``.
    """
    from scipy.linalg import qr  # only generic arms need it

    Y = _random_regressor(system, samples, seed)
    _, R, piv = qr(Y, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > diag[0] * 1e-10))
    base, dep = piv[:rank], piv[rank:]
    K = np.linalg.solve(R[:rank, :rank], R[:rank, rank:])
    K[np.abs(K) < 1e-10] = 0.0
    order = np.argsort(base)  # keep the natural link order in the names
    base, K = base[order], K[order]
    G = np.zeros((rank, Y.shape[1]))
    G[np.arange(rank), base] = 1.0
    G[:, dep] = K
    names = std_names(system.n_bodies)
    labels = []
    for r in range(rank):
        terms = [names[base[r]]] + [
            f"{'+' if c > 0 else '-'}{'' if abs(abs(c) - 1) < 1e-12 else f'{abs(c):.6g}*'}{names[j]}"
            for c, j in zip(K[r], dep, strict=True)
            if c != 0.0
        ]
        labels.append("".join(terms))
    return Grouping(tuple(labels), G, "numeric")


def grouping_for(system: RobotSystem) -> Grouping:
    """Table 3.4 when it is exact for this arm, else the numeric minimal set."""
    if system.dh is not None and system.n_joints == 6:
        g = table_3_4(system)
        if exactness_residual(system, g) < EXACTNESS_TOL:
            return g
    return numeric_grouping(system)
