"""The calibration file: JSON schema, atomic write keeping the previous, validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sahrs.calibration import Calibration
from sahrs.errors import CalibrationError, InputError
from sahrs.io.calfile import (
    SCHEMA_VERSION,
    calibration_to_dict,
    load_calibration,
    previous_path,
    save_calibration,
)


def _cal(rng, kind="inflight", flight="F1"):
    p = np.r_[rng.normal(0, 3000, 3), rng.normal(0, 0.02, 9)]
    A = rng.normal(size=(12, 12)) * np.r_[np.full(3, 50.0), np.full(9, 1e-3)][:, None]
    return Calibration(p, A @ A.T, kind=kind, provenance={"flight": flight, "duration_s": 1200.0,
                                                          "residuals_after": {"rms_norm_nT": 80.0}})


def test_roundtrip(tmp_path, rng):
    cal = _cal(rng)
    path = tmp_path / "cal.json"
    assert save_calibration(path, cal) is None
    back = load_calibration(path)
    np.testing.assert_array_equal(back.params, cal.params)
    np.testing.assert_array_equal(back.covariance, cal.covariance)
    assert back.kind == "inflight" and back.provenance["flight"] == "F1"
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == SCHEMA_VERSION and doc["format"] == "sahrs-calibration"
    assert doc["parameters"]["x1_bias_x"]["unit"] == "nT"
    assert "M b_r" in doc["model"]


def test_previous_file_is_kept(tmp_path, rng):
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(rng, flight="F1"))
    first = path.read_bytes()
    kept = save_calibration(path, _cal(rng, flight="F2"))
    assert kept == previous_path(path) and kept.read_bytes() == first
    assert load_calibration(path).provenance["flight"] == "F2"
    assert load_calibration(kept).provenance["flight"] == "F1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json", "cal.json.prev"]  # no temporaries


def test_implausible_calibration_is_never_written(tmp_path, rng):
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(rng, flight="F1"))
    before = path.read_bytes()
    bad = _cal(rng)
    bad = Calibration(np.r_[90000.0, bad.params[1:]], bad.covariance)
    with pytest.raises(CalibrationError, match="implausible x1_bias_x"):
        save_calibration(path, bad)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json"]


def _write(tmp_path, doc):
    p = tmp_path / "c.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(format="other"), "not a sahrs calibration"),
        (lambda d: d.update(schema_version=99), "newer than this sahrs supports"),
        (lambda d: d.update(schema_version="1"), "schema_version missing or not an integer"),
        (lambda d: d.update(model="something else"), "unknown error model"),
        (lambda d: d.update(kind="guess"), "kind must be one of"),
        (lambda d: d.pop("covariance"), "missing field 'covariance'"),
        (lambda d: d.update(params=d["params"][:11]), "params must be 12 numbers"),
        (lambda d: d["params"].__setitem__(3, None), "params must hold JSON numbers; got NoneType"),
        (lambda d: d["params"].__setitem__(3, float("nan")), "params contain NaN"),
        (lambda d: d["covariance"][0].__setitem__(1, 1e9), "not symmetric"),
        (lambda d: d["covariance"][0].__setitem__(0, -1.0), "negative variance"),
        (lambda d: (d["params"].__setitem__(4, 0.9), d.pop("parameters")), "implausible x5_scale_y"),
        (lambda d: d["parameters"]["x2_bias_y"].__setitem__("value", 1.0), "disagrees with params"),
    ],
)
def test_invalid_files_refused(tmp_path, rng, mutate, message):
    doc = calibration_to_dict(_cal(rng))
    if message == "disagrees with params":
        doc["params"][1] = 5.0
    mutate(doc)
    with pytest.raises(CalibrationError, match=message) as err:
        load_calibration(_write(tmp_path, doc))
    assert "c.json" in str(err.value)


def test_non_psd_covariance_refused(tmp_path, rng):
    doc = calibration_to_dict(_cal(rng))
    P = np.eye(12)
    P[0, 1] = P[1, 0] = 2.0  # correlation 2
    doc["covariance"] = P.tolist()
    with pytest.raises(CalibrationError, match="not positive semi-definite"):
        load_calibration(_write(tmp_path, doc))


def test_corrupt_json_refused(tmp_path, rng):
    path = tmp_path / "cal.json"
    save_calibration(path, _cal(rng))
    path.write_text(path.read_text()[:200])  # truncated
    with pytest.raises(CalibrationError, match="not valid JSON"):
        load_calibration(path)


def test_missing_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="calibration file .*: no such file"):
        load_calibration(tmp_path / "none.json")


def test_identity_roundtrip(tmp_path):
    path = tmp_path / "id.json"
    save_calibration(path, Calibration.identity())
    assert load_calibration(path).kind == "identity"
