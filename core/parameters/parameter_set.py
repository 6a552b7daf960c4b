"""Parameter sets: the three accepted forms, converted to one internal form.

Accepted (JSON; README "Parameter file"):

- ``{"format": "standard", "links": [[Jxx,Jxy,Jxz,Jyy,Jyz,Jzz,msx,msy,msz,m], ...]}``: one row
  a link, SI units, J about the link frame origin (SPEC §2);
- ``{"format": "wrench", "values": {"JxzR1": ..., ...}}``: the 41 wrench parameters of thesis
  Table 3.4, clean (no rotor inertia in JzzR1 / JzzR2);
- ``{"format": "thesis", "base": {...40 names of Table 3.3...}, "ext": {"Jd1", "Jd2", "JxzR1",
  "JyzR1", "msxR1", "msR", "mR"}}``: the lab's identified values, converted as SPEC §3 says.

Optional keys in every form: ``"name"``, ``"label"`` (e.g. "approximate reference, not
manufacturer data"), ``"provenance"`` (free JSON object: who, how, from which logs), and the
spreads ``"std"`` / ``"covariance"`` (:mod:`core.parameters.covariance`), kept as
``ParameterSet.uncertainty``.

Internal form (:class:`ParameterSet`): the grouped values ``p_grouped`` (r,) of the system's
grouping, and a standard-equivalent set ``p_std`` (n, 10) that groups to them exactly (the
given one for the standard form; otherwise the one nearest the system's reference set), which
the fast kernels use.  Both give the same fixed-base wrench.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from importlib import resources
from typing import Any

import numpy as np

from tipover.core.errors import InputError
from tipover.core.model.payload import payload_std
from tipover.core.model.system import RobotSystem, read_json
from tipover.core.parameters.covariance import UNCERTAINTY_KEYS, ParameterCovariance, parameter_uncertainty
from tipover.core.parameters.grouping import WRENCH_NAMES_3_4, Grouping, grouping_for

BUILTIN_REFERENCE = "roberta_reference_params.json"

THESIS_BASE_NAMES = tuple(
    ["JzzR1"]
    + [f"{p}R2" for p in ("Jxx", "Jxy", "Jxz", "Jyz", "Jzz", "msx", "msy")]
    + [
        name
        for i in (3, 4, 5, 6)
        for name in [f"{p}R{i}" for p in ("Jxx", "Jxy", "Jxz", "Jyz", "Jzz", "msx", "msy")] + [f"JdR{i}"]
    ]
)
THESIS_EXT_NAMES = ("Jd1", "Jd2", "JxzR1", "JyzR1", "msxR1", "msR", "mR")
_FORMATS = ("standard", "wrench", "thesis")
_COMMON_KEYS = {"format", "name", "label", "provenance", *UNCERTAINTY_KEYS}


@dataclass(frozen=True, eq=False)
class ParameterSet:
    """Dynamic parameters of one arm, in the internal form.

    p_grouped : (r,) grouped base-wrench parameters (``grouping.names``), SI units
    p_std : (n, 10) standard-equivalent parameters (exact when ``std_is_given``)
    completion : where the quantities the grouping cannot see (msz1, ...) come from when
        ``p_std`` is not given: "reference model" or "minimum-norm completion"; else None
    uncertainty : the file's spreads (``std`` / ``covariance``), None when it has none
    """

    name: str
    form: str
    grouping: Grouping
    p_grouped: np.ndarray
    p_std: np.ndarray
    std_is_given: bool
    completion: str | None = None
    label: str | None = None
    provenance: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    given: dict[str, Any] = field(default_factory=dict, repr=False)
    uncertainty: ParameterCovariance | None = None

    @property
    def arm_mass(self) -> float:
        """Total mass of the arm's links, kg (``mR``)."""
        return float(self.p_std[:, 9].sum())

    def grouped_dict(self) -> dict[str, float]:
        return dict(zip(self.grouping.names, map(float, self.p_grouped), strict=True))


def _number(v: Any, source: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise InputError(f"expected a number, got {type(v).__name__} {v!r}", source=source, field=where)
    if not math.isfinite(v):
        raise InputError(f"value is {v} (must be finite)", source=source, field=where)
    return float(v)


def _named_values(obj: Any, expected: tuple[str, ...], source: str, where: str) -> dict[str, float]:
    if not isinstance(obj, dict):
        raise InputError(
            f"expected an object of named values, got {type(obj).__name__}", source=source, field=where
        )
    unknown = [k for k in obj if k not in expected]
    if unknown:
        raise InputError(
            f"unknown parameter name(s) {', '.join(map(repr, unknown))}",
            source=source,
            field=f"{where}.{unknown[0]}",
            hint=f"expected the {len(expected)} names {' '.join(expected)}",
        )
    missing = [k for k in expected if k not in obj]
    if missing:
        raise InputError(
            f"missing {len(missing)} parameter(s): {' '.join(missing)}", source=source, field=where
        )
    return {k: _number(obj[k], source, f"{where}.{k}") for k in expected}


def _check_keys(data: dict[str, Any], allowed: set[str], source: str) -> None:
    extra = sorted(set(data) - allowed - _COMMON_KEYS)
    if extra:
        raise InputError(
            f"unknown key {extra[0]!r} for format {data.get('format')!r}",
            source=source,
            field=extra[0],
            hint=f"allowed: {', '.join(sorted(allowed | _COMMON_KEYS))}",
        )


def _builtin_reference() -> dict[str, Any]:
    raw = resources.files("tipover.core.presets").joinpath(BUILTIN_REFERENCE).read_bytes()
    return read_json(raw, f"built-in {BUILTIN_REFERENCE}")


def _fits_builtin_arm(system: RobotSystem) -> bool:
    """True when the system's arm has the built-in Roberta geometry (the reference is for it)."""
    from tipover.core.model.system import load_system

    builtin = load_system()
    if system.dh is None or builtin.dh is None or system.flange is None or builtin.flange is None:
        return False
    return (
        system.dh.shape == builtin.dh.shape
        and np.allclose(system.dh, builtin.dh, atol=1e-12)
        and np.allclose(system.flange, builtin.flange, atol=1e-12)
    )


def _reference_std(system: RobotSystem) -> np.ndarray | None:
    """The built-in reference standard set when the arm is the built-in one, else None."""
    return np.array(_builtin_reference()["links"], dtype=float) if _fits_builtin_arm(system) else None


def parameters_from_dict(
    data: dict[str, Any],
    system: RobotSystem,
    *,
    source: str = "parameters",
    reference_std: np.ndarray | None = None,
) -> ParameterSet:
    """Validate one parameter document and convert it to the internal form."""
    fmt = data.get("format")
    if fmt not in _FORMATS:
        raise InputError(
            f"unknown or missing format {fmt!r}",
            source=source,
            field="format",
            hint=f"one of {', '.join(_FORMATS)}",
        )
    grouping = grouping_for(system)
    warnings: list[str] = []
    name = str(data.get("name") or os.path.basename(source))
    label = data.get("label")
    provenance = data.get("provenance") or {}
    if not isinstance(provenance, dict):
        raise InputError("provenance must be a JSON object", source=source, field="provenance")
    if reference_std is None and fmt != "standard":
        reference_std = _reference_std(system)

    if fmt == "standard":
        _check_keys(data, {"links"}, source)
        links = data.get("links")
        n = system.n_bodies
        if not isinstance(links, list) or len(links) != n:
            got = len(links) if isinstance(links, list) else type(links).__name__
            raise InputError(
                f"expected {n} links (one row per moving body of {system.name}, in `tipover system show` "
                f"order), got {got}",
                source=source,
                field="links",
            )
        rows = []
        for i, row in enumerate(links):
            if not isinstance(row, list) or len(row) != 10:
                raise InputError(
                    "each link needs 10 values Jxx Jxy Jxz Jyy Jyz Jzz msx msy msz m",
                    source=source,
                    field=f"links[{i}]",
                )
            rows.append([_number(v, source, f"links[{i}][{j}]") for j, v in enumerate(row)])
        p_std = np.array(rows)
        for i, m in enumerate(p_std[:, 9]):
            if m < 0:
                raise InputError(
                    f"link {i + 1} has negative mass {m} kg", source=source, field=f"links[{i}][9]"
                )
        p_grouped = grouping.group(p_std)
        std_given = True
        completion = None
    else:
        if grouping.kind != "table-3.4":
            raise InputError(
                f"the {fmt!r} form uses the named parameters of thesis Table 3.4, which do not apply "
                f"to the arm of {system.name!r}",
                source=source,
                field="format",
                hint="give standard parameters (format 'standard') for this arm",
            )
        if fmt == "wrench":
            _check_keys(data, {"values"}, source)
            vals = _named_values(data.get("values"), tuple(WRENCH_NAMES_3_4), source, "values")
        else:
            _check_keys(data, {"base", "ext"}, source)
            base = _named_values(data.get("base"), THESIS_BASE_NAMES, source, "base")
            ext = _named_values(data.get("ext"), THESIS_EXT_NAMES, source, "ext")
            vals = {k: base[k] for k in WRENCH_NAMES_3_4 if k in base}
            vals |= {k: ext[k] for k in ("JxzR1", "JyzR1", "msxR1", "msR", "mR")}
            vals["JzzR1"] = base["JzzR1"] - ext["Jd1"]
            vals["JzzR2"] = base["JzzR2"] - ext["Jd2"]
            rotor = {
                "Jd1": ext["Jd1"],
                "Jd2": ext["Jd2"],
                **{f"JdR{i}": base[f"JdR{i}"] for i in (3, 4, 5, 6)},
            }
            warnings += [
                f"{k} = {v:g} kg m^2 < 0 is unphysical (a rotor inertia); stored as given"
                for k, v in rotor.items()
                if v < 0
            ]
        if vals["mR"] <= 0:
            raise InputError(
                f"total arm mass mR = {vals['mR']} kg must be positive", source=source, field="mR"
            )
        p_grouped = np.array([vals[k] for k in WRENCH_NAMES_3_4])
        p_std = grouping.std_equivalent(p_grouped, reference_std)
        std_given = False
        completion = "reference model" if reference_std is not None else "minimum-norm completion"
        if reference_std is not None:
            warnings.append(
                "quantities a fixed-base wrench cannot see (e.g. msz1) are taken from the reference model"
            )
    uncertainty = parameter_uncertainty(data, grouping, float(p_std[0, 8]), std_given, source=source)
    return ParameterSet(
        name=name,
        form=fmt,
        grouping=grouping,
        p_grouped=p_grouped,
        p_std=p_std,
        std_is_given=std_given,
        completion=completion,
        label=label,
        provenance=provenance,
        warnings=tuple(warnings),
        given=data,
        uncertainty=uncertainty,
    )


def load_parameters(
    src: str | os.PathLike[str] | bytes | dict[str, Any] | None, system: RobotSystem
) -> ParameterSet:
    """Load a parameter file for ``system``; ``None`` gives the system file's own parameters
    (a URDF's inertials, ``parameters`` in the file) or else the built-in reference set."""
    if src is None and system.default_parameters is not None:
        return parameters_from_dict(system.default_parameters, system, source=f"{system.name} (system file)")
    if src is None:
        if not _fits_builtin_arm(system):
            raise InputError(
                f"the built-in reference parameters are for the Roberta P80.800 arm, not for "
                f"the arm of {system.name!r}",
                hint="give a parameter file (--params)",
            )
        source = f"built-in {BUILTIN_REFERENCE}"
        data = _builtin_reference()
    else:
        source = os.fspath(src) if isinstance(src, str | os.PathLike) else "parameters"
        data = read_json(src, source, "parameter file")
    return parameters_from_dict(data, system, source=source)


def with_payload(
    params: ParameterSet,
    system: RobotSystem,
    mass: float,
    com_e: np.ndarray,
    inertia_e: np.ndarray | None = None,
) -> ParameterSet:
    """The parameter set with a rigid payload added to the body holding the flange (SPEC §3: exact in
    grouped form, ``p_grouped + G @ dp_std``)."""
    d = np.zeros_like(params.p_std)
    d[system.tree.tool_body] = payload_std(system, mass, com_e, inertia_e)
    return replace(
        params,
        name=f"{params.name} + payload {mass:g} kg",
        p_std=params.p_std + d,
        p_grouped=params.p_grouped + params.grouping.group(d),
    )
