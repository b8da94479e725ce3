"""The ``sahrs`` top-level API: the main entry points, loaded lazily, with readable signatures."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys

import pytest

import sahrs


def test_import_sahrs_loads_no_heavy_module():
    code = ("import sys, sahrs\n"
            "print(','.join(sorted(n for n in ('numpy', 'numba', 'scipy', 'matplotlib', 'jsbsim') if n in sys.modules)))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "", f"import sahrs loads {res.stdout.strip()}"


@pytest.mark.parametrize("name", [n for n in sahrs.__all__ if n not in ("__version__", "G0")])
def test_entry_point_is_the_modules_own(name):
    obj = getattr(sahrs, name)
    module = importlib.import_module(sahrs._LAZY[name])
    assert obj is getattr(module, name)
    assert name in dir(sahrs)
    if callable(obj) and not inspect.isclass(obj):
        for p in inspect.signature(obj).parameters.values():
            if p.default is not inspect.Parameter.empty:
                assert len(repr(p.default)) <= 60, f"sahrs.{name}({p.name}=...) shows a {len(repr(p.default))}-character default"


def test_main_entry_points_are_there():
    for name in ("run_batch", "Estimator", "Settings", "field_ned", "simulate", "evaluate", "read_record",
                 "Calibration", "calibrate_inflight", "monitor_ins", "build_report", "write_report"):
        assert name in sahrs.__all__, name


def test_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nosuchthing'"):
        sahrs.nosuchthing  # noqa: B018


def test_help_of_evaluate_names_the_requirements_without_listing_them():
    sig = inspect.signature(sahrs.evaluate)
    assert sig.parameters["requirements"].default is None
    assert "Requirement(" not in str(sig)
    assert "REQUIREMENTS" in sahrs.evaluate.__doc__
