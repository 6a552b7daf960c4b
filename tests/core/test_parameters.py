"""Parameter forms: all three give the same wrench; bad documents give clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tipover.core.errors import InputError
from tipover.core.mechanics.dynamics import base_wrench, regressor_std
from tipover.core.parameters.grouping import WRENCH_NAMES_3_4
from tipover.core.parameters.parameter_set import THESIS_BASE_NAMES, load_parameters, parameters_from_dict
from tipover.core.presets.reference_model import document

from .conftest import THESIS_EXT_4_2, random_arm, random_std_params


def forms_of(P_std, roberta, jd=(4.063, -1.155, 0.3, 0.2, 0.1, 0.05)):
    """The standard set and its wrench and thesis forms (rotor inertias jd put back in)."""
    std = {"format": "standard", "links": P_std.tolist()}
    g = parameters_from_dict(std, roberta).grouped_dict()
    wrench = {"format": "wrench", "values": g}
    base = {k: g[k] for k in THESIS_BASE_NAMES if k in g}
    base["JzzR1"] = g["JzzR1"] + jd[0]
    base["JzzR2"] = g["JzzR2"] + jd[1]
    base |= {f"JdR{i}": jd[i - 1] for i in (3, 4, 5, 6)}
    ext = {"Jd1": jd[0], "Jd2": jd[1], **{k: g[k] for k in ("JxzR1", "JyzR1", "msxR1", "msR", "mR")}}
    thesis = {"format": "thesis", "base": base, "ext": ext}
    return std, wrench, thesis


def test_three_forms_give_the_same_wrench(roberta):
    rng = np.random.default_rng(0)
    P = random_std_params(rng, 6)
    q, qd, qdd = rng.normal(size=(3, 200, 6))
    sets = [parameters_from_dict(d, roberta) for d in forms_of(P, roberta)]
    ref = base_wrench(roberta, P, q, qd, qdd)
    Y = regressor_std(roberta, q, qd, qdd)
    for ps in sets:
        np.testing.assert_allclose(ps.grouping.group(ps.p_std), ps.p_grouped, rtol=0, atol=1e-12)
        f = base_wrench(roberta, ps.p_std, q, qd, qdd)
        assert np.abs(f - ref).max() < 1e-10 * np.abs(ref).max(), ps.form
        assert np.abs(ps.grouping.regressor(Y) @ ps.p_grouped - ref).max() < 1e-10 * np.abs(ref).max()
    assert sets[0].std_is_given and not sets[1].std_is_given


def test_thesis_form_conversion_as_spec_says(roberta):
    """Entries 1,2,4,5,6 from ext; 3 = JzzR1 - Jd1; 11 = JzzR2 - Jd2; the rest from base."""
    base = {k: float(i + 1) for i, k in enumerate(THESIS_BASE_NAMES)}
    ext = dict(THESIS_EXT_4_2)
    ps = parameters_from_dict({"format": "thesis", "base": base, "ext": ext}, roberta)
    g = ps.grouped_dict()
    assert [g[k] for k in ("JxzR1", "JyzR1", "msxR1", "msR", "mR")] == [1.139, 0.701, -0.588, -0.314, 23.157]
    assert g["JzzR1"] == pytest.approx(base["JzzR1"] - 4.063)
    assert g["JzzR2"] == pytest.approx(base["JzzR2"] + 1.155)
    assert g["msyR6"] == base["msyR6"] and g["JxxR3"] == base["JxxR3"]
    assert any("Jd2" in w and "unphysical" in w for w in ps.warnings)
    assert ps.arm_mass == pytest.approx(23.157)


def test_reference_set_is_labelled_and_matches_its_builder(roberta, reference):
    assert reference.label == "approximate reference, not manufacturer data"
    assert reference.arm_mass == pytest.approx(23.157, abs=1e-9)
    np.testing.assert_allclose(reference.p_std, np.array(document()["links"]), atol=1e-12)


def test_named_forms_rejected_for_other_arms():
    arm = random_arm(np.random.default_rng(1), 4)
    with pytest.raises(InputError, match=r"Table 3\.4"):
        parameters_from_dict({"format": "wrench", "values": {}}, arm)
    P = random_std_params(np.random.default_rng(2), 4)
    ps = parameters_from_dict({"format": "standard", "links": P.tolist()}, arm)
    assert ps.grouping.kind == "numeric"


GOOD_WRENCH = {k: 0.1 for k in WRENCH_NAMES_3_4} | {"mR": 23.0}


@pytest.mark.parametrize(
    ("doc", "needle", "field"),
    [
        ({"links": []}, "unknown or missing format", "format"),
        ({"format": "urdf"}, "unknown or missing format", "format"),
        ({"format": "standard", "links": [[0.0] * 10] * 5}, "expected 6 links", "links"),
        ({"format": "standard", "links": [[0.0] * 9] * 6}, "10 values", "links[0]"),
        (
            {"format": "standard", "links": [[0.0] * 10] * 5 + [[0.0] * 9 + [float("nan")]]},
            "must be finite",
            "links[5][9]",
        ),
        (
            {"format": "standard", "links": [[0.0] * 10] * 5 + [[0.0] * 9 + ["2"]]},
            "expected a number",
            "links[5][9]",
        ),
        (
            {"format": "standard", "links": [[0.0] * 10] * 5 + [[0.0] * 9 + [-1.0]]},
            "negative mass",
            "links[5][9]",
        ),
        (
            {"format": "wrench", "values": GOOD_WRENCH | {"JzzR7": 1.0}},
            "unknown parameter name",
            "values.JzzR7",
        ),
        (
            {"format": "wrench", "values": {k: v for k, v in GOOD_WRENCH.items() if k != "msyR4"}},
            "missing 1 parameter(s): msyR4",
            "values",
        ),
        ({"format": "wrench", "values": GOOD_WRENCH | {"mR": -3.0}}, "must be positive", "mR"),
        ({"format": "wrench", "values": GOOD_WRENCH, "extra": 1}, "unknown key 'extra'", "extra"),
        ({"format": "thesis", "base": {}, "ext": {}}, "missing 40 parameter(s)", "base"),
    ],
)
def test_bad_parameter_documents(roberta, doc, needle, field):
    with pytest.raises(InputError) as e:
        parameters_from_dict(doc, roberta, source="p.json")
    assert needle in str(e.value)
    assert e.value.field == field
    assert str(e.value).startswith("p.json")


def test_bad_json_file_reports_line(tmp_path, roberta):
    p = tmp_path / "p.json"
    p.write_text('{"format": "standard",\n "links": [1, 2,]\n}')
    with pytest.raises(InputError) as e:
        load_parameters(p, roberta)
    assert e.value.row == 2 and "invalid JSON" in str(e.value)
    json.loads(json.dumps(e.value.to_dict()))


def test_builtin_reference_is_refused_for_another_arm():
    arm = random_arm(np.random.default_rng(3), 6)
    with pytest.raises(InputError, match="built-in reference parameters are for the Roberta"):
        load_parameters(None, arm)
