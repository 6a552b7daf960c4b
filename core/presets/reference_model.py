"""How the approximate Roberta P80.800 reference parameters were made (SPEC §3).

No manufacturer data exists.  Each link is a solid cylinder of plausible size placed along the
MDH geometry (Table 2.1), with masses chosen to add up to the identified total
m_R = 23.157 kg (thesis Table 4.2).  Standard parameters follow as
``J_O = J_G - m s^ s^`` (about the link frame origin), ``ms = m s``.

Regenerate ``roberta_reference_params.json`` with ``python -m core.presets.reference_model``;
a test checks that the file and this builder agree.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

# link: mass kg, COM in S_i (m), cylinder axis in S_i, length m, radius m
LINKS = [
    (5.5, (-0.02, 0.0, 0.09), "z", 0.20, 0.070),  # column and shoulder housing
    (6.2, (0.17, 0.0, 0.0), "x", 0.45, 0.060),  # upper arm, along x2 towards joint 3
    (3.0, (0.0, -0.06, 0.0), "y", 0.15, 0.060),  # elbow housing, forearm starts along -y3
    (3.6, (0.0, 0.0, -0.16), "z", 0.35, 0.050),  # forearm, ends at the wrist (S_4 origin)
    (2.3, (0.0, 0.02, 0.0), "z", 0.12, 0.050),  # wrist
    (2.557, (0.0, 0.0, 0.12), "z", 0.25, 0.045),  # last link to the flange (r = 0.318 m)
]
TOTAL_MASS = 23.157


def _cylinder_inertia(m: float, axis: str, length: float, radius: float) -> np.ndarray:
    along = 0.5 * m * radius**2
    across = m * (3 * radius**2 + length**2) / 12
    return np.diag([along if a == axis else across for a in "xyz"])


def standard_parameters() -> np.ndarray:
    """(6, 10) standard parameters Jxx Jxy Jxz Jyy Jyz Jzz msx msy msz m, about frame origins."""
    rows = []
    for m, com, axis, length, radius in LINKS:
        s = np.array(com)
        J = _cylinder_inertia(m, axis, length, radius) + m * (s @ s * np.eye(3) - np.outer(s, s))
        rows.append([J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2], *(m * s), m])
    return np.array(rows)


def document() -> dict[str, Any]:
    p = standard_parameters()
    assert abs(p[:, 9].sum() - TOTAL_MASS) < 1e-12
    return {
        "format": "standard",
        "name": "roberta-p80-reference",
        "label": "approximate reference, not manufacturer data",
        "provenance": {
            "method": "cylinders along the MDH geometry (core/presets/reference_model.py)",
            "total_mass_kg": TOTAL_MASS,
            "total_mass_source": "identified m_R, thesis Table 4.2",
        },
        "links": [[round(float(v), 12) for v in row] for row in p],
    }


if __name__ == "__main__":
    out = Path(__file__).with_name("roberta_reference_params.json")
    doc = document()
    links: list[list[float]] = doc.pop("links")
    text = json.dumps(doc, indent=1)[:-2]  # reopen the object to append the rows, one per line
    rows = ",\n  ".join(json.dumps(row) for row in links)
    out.write_text(f'{text},\n "links": [\n  {rows}\n ]\n}}\n')
    print(f"wrote {out}")
