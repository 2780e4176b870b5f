"""Failures raise LayeredError with the library's status, layer, field, line/column and, for
batch calls, the lowest failed row; Python-level misuse raises ValueError."""

import numpy as np
import pytest

import layered
from conftest import coated_diffuse, hemisphere


def raises(f):
    with pytest.raises(layered.LayeredError) as e:
        f()
    return e.value


def test_json_errors(tmp_path):
    e = raises(lambda: layered.Material.from_json('{"layers": [\n  {"interface": }]}'))
    assert e.status_name == "JSON_SYNTAX" and e.line == 2 and e.column is not None
    e = raises(lambda: layered.Material.from_dict(
        {"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0.1, "colour": 1}]}))
    assert e.status_name == "JSON_SCHEMA" and e.layer == 0 and "colour" in e.message
    e = raises(lambda: layered.Material.from_dict(
        {"layers": [{"interface": "dielectric", "ior": 200, "alpha": 0.1},
                    {"interface": "diffuse", "albedo": 0.5}]}))
    assert (e.status_name, e.layer, e.field) == ("INVALID_VALUE", 0, "ior")
    assert e.status == 6 and "ior" in str(e)
    e = raises(lambda: layered.Material.from_dict({"materials": {"a": {"layers": []}}}, "b"))
    assert e.status_name == "JSON_UNKNOWN_MATERIAL"
    # A texture needs a callback, which Python materials do not have: the file loads (a
    # renderer attaches its callback after loading), but it cannot be shaded.
    tex = layered.Material.from_dict(
        {"layers": [{"interface": "diffuse", "albedo": {"texture": 1}}]})
    for call in (tex.validate, lambda: tex.eval([0, 0, 1], [0, 0, 1]),
                 lambda: tex.sample([0, 0, 1])):
        e = raises(call)
        assert (e.status_name, e.layer, e.field, e.row) == ("TEXTURE_MISSING", 0, "albedo", None)
    p = tmp_path / "bad.json"
    p.write_text('{"layers": [{"interface": "conductor"}]}')
    e = raises(lambda: layered.load(p))
    assert e.status_name == "JSON_SCHEMA" and e.line == 1
    with pytest.raises(FileNotFoundError):
        layered.load(tmp_path / "missing.json")


def test_bad_rows_name_the_lowest():
    m = coated_diffuse()
    wi, wo = hemisphere(100, 1), hemisphere(100, 2)
    wi[40] = np.nan
    wo[12] = 0
    e = raises(lambda: m.eval(wi, wo))
    assert (e.status_name, e.row, e.field) == ("INVALID_DIRECTION", 12, "wo")
    assert e.message.startswith("row 12: wo: ")
    e = raises(lambda: m.pdf(wi, wo, threads=1))
    assert (e.row, e.field) == (12, "wo")
    e = raises(lambda: m.sample(wi))  # sample reads no wo
    assert (e.row, e.field) == (40, "wi")
    e = raises(lambda: m.albedo(wi[38:42], samples=10))
    assert (e.row, e.field, e.status_name) == (2, "wi", "INVALID_DIRECTION")
    assert e.message.startswith("row 2: wi: ")


def test_call_errors():
    m = coated_diffuse()
    e = raises(lambda: m.eval([0, 0, 1], [0, 0, 1], samples=0))
    assert (e.status_name, e.field, e.row) == ("INVALID_ARGUMENT", "samples", None)
    smooth = layered.Material.from_dict({"estimator": "bidirectional", "layers": [
        {"interface": "dielectric", "ior": 1.5, "alpha": 0},
        {"interface": "diffuse", "albedo": 0.5}]})
    e = raises(lambda: smooth.eval([0, 0, 1], hemisphere(10)))
    assert (e.status_name, e.field, e.row) == ("UNSUPPORTED", "estimator", None)
    # Sampling works with it: the walk is shared by both estimators.
    assert smooth.sample(hemisphere(10)).flags.any()
    for bad in (dict(seed=-1), dict(seed=1 << 64), dict(threads=-1), dict(samples=1 << 32)):
        with pytest.raises(ValueError):
            m.eval([0, 0, 1], [0, 0, 1], **bad)
    with pytest.raises(ValueError):
        m.albedo([0, 0, 1], samples=0)
