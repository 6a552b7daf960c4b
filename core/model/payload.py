"""Rigid payloads held at the flange between a grasp and a release time (SPEC §3).

A payload is a rigid body fixed to the last link while held: mass (kg), centre of mass in the
flange frame S_e (m) and, optionally, the inertia about its COM in S_e (kg m^2; default a
point mass).  It is held at the samples with ``t_grasp <= t < t_release``; several payloads
may be held one after the other, or at once.  Its base wrench is that of its standard
parameters on the last link (:func:`core.mechanics.payload_wrench.payload_wrench`): the base wrench is linear
in the standard parameters, so adding it is exact, and in grouped form it is ``G dp_std``.

Where payloads come from (all in the trajectory's time, s):

- CSV, per sample: ``payload_mass`` (kg, 0 when nothing is held), ``payload_x``,
  ``payload_y``, ``payload_z`` (COM in S_e, m) and optionally ``payload_ixx``,
  ``payload_iyy``, ``payload_izz``, ``payload_ixy``, ``payload_ixz``, ``payload_iyz``
  (kg m^2 about the COM, in S_e).  Each run of samples with the same non-zero payload is one
  payload: grasped at its first sample, released at the first sample after it.
- JSON, top level: ``"payloads": [{"mass": 2.0, "com": [0, 0, 0.05],
  "inertia": [[..], [..], [..]] (optional), "t_grasp": 1.0, "t_release": 3.5}]``;
  ``t_release`` may be omitted or null: held to the end.
- :class:`core.analysis.AnalysisOptions` ``payloads`` and ``tipover analyze --payload
  mass,x,y,z,t_grasp[,t_release]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tipover.core.errors import InputError, Location
from tipover.core.model.system import RobotSystem

CSV_MASS = "payload_mass"
CSV_COM = ("payload_x", "payload_y", "payload_z")
CSV_INERTIA = ("payload_ixx", "payload_iyy", "payload_izz", "payload_ixy", "payload_ixz", "payload_iyz")
CSV_COLUMNS = (CSV_MASS, *CSV_COM, *CSV_INERTIA)
_SUMMARY_NAMES = {"mass": "mass_kg", "com": "com_e_m", "inertia": "inertia_e"}


@dataclass(frozen=True)
class Payload:
    """One rigid payload and when it is held.

    mass : kg (> 0); com_e : (3,) m, COM in S_e; inertia_e : (3, 3) kg m^2 about the COM in
    S_e, or None for a point mass; held for ``t_grasp <= t < t_release`` (s; ``inf``: to the
    end).
    """

    mass: float
    com_e: tuple[float, float, float]
    inertia_e: tuple[tuple[float, float, float], ...] | None
    t_grasp: float
    t_release: float = math.inf

    def held(self, t: np.ndarray) -> np.ndarray:
        """(N,) bool: the samples at which the payload is held."""
        return (t >= self.t_grasp) & (t < self.t_release)

    def to_json(self) -> dict[str, Any]:
        """The payload as an entry of a trajectory file's ``"payloads"`` list (what
        :func:`payloads_from_json` reads): kg, m in S_e, kg m^2 about the COM in S_e, s."""
        return {
            "mass": self.mass,
            "com": list(self.com_e),
            "inertia": None if self.inertia_e is None else [list(r) for r in self.inertia_e],
            "t_grasp": self.t_grasp,
            "t_release": None if math.isinf(self.t_release) else self.t_release,
        }

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary entry: :meth:`to_json` with the units in the names."""
        return {_SUMMARY_NAMES.get(k, k): v for k, v in self.to_json().items()}


def make_payload(
    mass: float,
    com_e: Sequence[float],
    inertia_e: Any = None,
    t_grasp: float = -math.inf,
    t_release: float | None = None,
    **where: Any,
) -> Payload:
    """Validated :class:`Payload`; ``where`` locates errors (InputError keyword arguments)."""
    values = [mass, *com_e, t_grasp] + ([] if t_release is None else [t_release])
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        raise InputError("payload mass, COM and times must be numbers", **where)
    if not (math.isfinite(mass) and mass > 0):
        raise InputError(f"payload mass {mass} kg must be positive and finite", **where)
    if len(com_e) != 3 or not all(math.isfinite(c) for c in com_e):
        raise InputError("payload COM must be 3 finite numbers [x, y, z] in m, flange frame S_e", **where)
    release = math.inf if t_release is None else float(t_release)
    if math.isnan(t_grasp) or math.isnan(release) or not release > t_grasp:
        raise InputError(
            f"payload released at t = {release:g} s, not after its grasp at t = {t_grasp:g} s",
            hint="t_release must be later than t_grasp",
            **where,
        )
    inertia = None
    if inertia_e is not None:
        try:
            I_e = np.array(inertia_e, dtype=float)
        except (TypeError, ValueError):
            raise InputError("payload inertia must be a 3 x 3 matrix of numbers, kg m^2", **where) from None
        if I_e.shape != (3, 3) or not np.isfinite(I_e).all():
            raise InputError(f"payload inertia must be a finite 3 x 3 matrix, got shape {I_e.shape}", **where)
        if np.abs(I_e - I_e.T).max() > 1e-9 * max(1.0, np.abs(I_e).max()):
            raise InputError("payload inertia matrix is not symmetric", **where)
        eig = np.linalg.eigvalsh(I_e)
        if eig[0] < -1e-12 or eig[2] > eig[0] + eig[1] + 1e-9 * max(1.0, eig[2]):
            raise InputError(
                f"payload inertia is not physical (principal moments {eig.round(6).tolist()} kg m^2)",
                hint="principal moments must be >= 0 and each at most the sum of the other two",
                **where,
            )
        inertia = tuple((float(row[0]), float(row[1]), float(row[2])) for row in I_e)
    com = (float(com_e[0]), float(com_e[1]), float(com_e[2]))
    return Payload(float(mass), com, inertia, float(t_grasp), release)


def parse_payload_option(text: str) -> Payload:
    """``mass,x,y,z,t_grasp[,t_release]`` (kg, m in S_e, s) as given to ``--payload``."""
    where: Location = {"field": "--payload"}
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(
            f"cannot read {text!r}", hint="give mass,x,y,z,t_grasp[,t_release] in kg, m, s", **where
        ) from None
    if len(values) not in (5, 6):
        raise InputError(
            f"{len(values)} values in {text!r}",
            hint="give mass,x,y,z,t_grasp[,t_release] in kg, m, s",
            **where,
        )
    return make_payload(
        values[0], values[1:4], None, values[4], values[5] if len(values) == 6 else None, **where
    )


def payloads_from_json(value: Any, source: str, field: str = "payloads") -> tuple[Payload, ...]:
    """The ``"payloads"`` list of a JSON trajectory file."""
    if not isinstance(value, list):
        raise InputError("must be a list of payload objects", source=source, field=field)
    out = []
    keys = {"mass", "com", "inertia", "t_grasp", "t_release"}
    for i, item in enumerate(value):
        where: Location = {"source": source, "field": f"{field}[{i}]"}
        if not isinstance(item, dict):
            raise InputError("must be an object {mass, com, t_grasp, t_release}", **where)
        unknown = sorted(set(item) - keys)
        if unknown:
            raise InputError(
                f"unknown key {unknown[0]!r}", hint=f"allowed: {', '.join(sorted(keys))}", **where
            )
        for key in ("mass", "com", "t_grasp"):
            if key not in item:
                raise InputError(f"missing {key!r}", **where)
        com = item["com"]
        if not isinstance(com, list):
            raise InputError("com must be a list [x, y, z] in m", source=source, field=f"{field}[{i}].com")
        out.append(
            make_payload(
                item["mass"], com, item.get("inertia"), item["t_grasp"], item.get("t_release"), **where
            )
        )
    return tuple(out)


def payloads_from_columns(
    t: np.ndarray,
    columns: Mapping[str, np.ndarray],
    source: str,
    locate: Callable[[int, str], dict[str, Any]],
) -> tuple[Payload, ...]:
    """Payloads from the per-sample CSV columns (see the module docstring).

    t : (N,) s; columns : name -> (N,) values of the ``CSV_COLUMNS`` present;
    locate(sample, column) -> InputError location (row, column) of a cell.
    """
    given = [c for c in CSV_COLUMNS if c in columns]
    if not given:
        return ()
    needed = [CSV_MASS, *CSV_COM]
    inertia_given = [c for c in CSV_INERTIA if c in columns]
    missing = [c for c in needed if c not in columns]
    if inertia_given and len(inertia_given) < len(CSV_INERTIA):
        missing += [c for c in CSV_INERTIA if c not in columns]
    if missing:
        raise InputError(
            f"payload columns incomplete: missing {', '.join(missing)}",
            source=source,
            hint="give payload_mass, payload_x, payload_y, payload_z (and all six payload_i.. or none)",
        )
    rows = np.column_stack([columns[c] for c in (*needed, *inertia_given)])
    bad = ~np.isfinite(rows)
    if bad.any():
        i, j = divmod(int(np.flatnonzero(bad)[0]), rows.shape[1])
        raise InputError(
            "payload value is not a finite number", source=source, **locate(i, (*needed, *inertia_given)[j])
        )
    if (rows[:, 0] < 0).any():
        i = int(np.flatnonzero(rows[:, 0] < 0)[0])
        raise InputError(f"negative payload mass {rows[i, 0]:g} kg", source=source, **locate(i, CSV_MASS))
    held = rows[:, 0] > 0
    change = np.ones(len(t), dtype=bool)
    change[1:] = (rows[1:] != rows[:-1]).any(axis=1) | (held[1:] != held[:-1])
    starts = np.flatnonzero(change)
    stops = np.append(starts[1:], len(t))
    out = []
    for start, stop in zip(starts.tolist(), stops.tolist(), strict=True):
        if not held[start]:
            continue
        r = rows[start]
        inertia = None
        if inertia_given:
            ixx, iyy, izz, ixy, ixz, iyz = r[4:]
            inertia = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
        release = float(t[stop]) if stop < len(t) else None
        out.append(
            make_payload(
                float(r[0]),
                r[1:4].tolist(),
                inertia,
                float(t[start]),
                release,
                source=source,
                **locate(start, CSV_MASS),
            )
        )
    return tuple(out)


def held_mass(payloads: Sequence[Payload], t: np.ndarray) -> np.ndarray:
    """(N,) kg: total payload mass held at each sample."""
    m = np.zeros(len(t))
    for p in payloads:
        m += p.mass * p.held(t)
    return m


def payload_std(
    system: RobotSystem, mass: float, com_e: np.ndarray, inertia_e: np.ndarray | None = None
) -> np.ndarray:
    """Standard parameters (10,) of a rigid payload held at the flange S_e, in the frame of the
    body holding it (``system.tree.tool_body``).

    mass kg; com_e (3,) m, COM in the flange frame S_e; inertia_e (3, 3) kg m^2 about the COM
    in S_e (default a point mass).
    """
    R, p = system.tree.R_tool, system.tree.p_tool
    c = R @ np.asarray(com_e, dtype=float) + p
    I_G = np.zeros((3, 3)) if inertia_e is None else R @ np.asarray(inertia_e, dtype=float) @ R.T
    J = I_G + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *(mass * c), mass])
