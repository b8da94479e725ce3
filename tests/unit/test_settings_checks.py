"""One validation for every settings class: sahrs.validation.check_setting's rules."""

import math

import pytest

from sahrs.calibration import CalibrationSettings, GroundSettings
from sahrs.errors import InputError
from sahrs.estimator import Settings
from sahrs.monitor import GyroVoteSettings, InsMonitorSettings, SensorHealthSettings
from sahrs.validation import CHECKS, check_setting


@pytest.mark.parametrize(
    "check,good,bad",
    [
        (">=0", (0, 0.0, 2.5), (-1e-9, math.inf, math.nan, True, "1")),
        (">0", (1e-9, 3), (0, -1.0, math.inf)),
        ("fraction", (1e-9, 1.0), (0.0, 1.5)),
        ("[0,1]", (0.0, 1.0), (-0.1, 1.01)),
        ("count", (1, 300), (0, 2.0, True)),
    ],
)
def test_rules(check, good, bad):
    assert check in CHECKS
    for v in good:
        check_setting("x", v, check)
    for v in bad:
        with pytest.raises(InputError, match="^x must be"):
            check_setting("x", v, check)


def test_choice_and_error_class():
    check_setting("mode", "a", "choice", ("a", "b"))
    with pytest.raises(ValueError, match=r"mode must be one of \('a', 'b'\), not 'c'"):
        check_setting("mode", "c", "choice", ("a", "b"), error=ValueError)


@pytest.mark.parametrize(
    "cls,field,value",
    [
        (InsMonitorSettings, "k_sigma", 0.0),
        (InsMonitorSettings, "start_s", -1.0),
        (InsMonitorSettings, "persist_fraction", 1.5),
        (InsMonitorSettings, "max_reject_fraction", -0.1),
        (GyroVoteSettings, "persist_s", 0.0),
        (GyroVoteSettings, "decay", math.nan),
        (SensorHealthSettings, "mag_spike_nT", -1.0),
        (SensorHealthSettings, "noise_samples", 0),
        (CalibrationSettings, "gate_chi2", 0.0),
        (GroundSettings, "outlier_k", 0.0),
        (GroundSettings, "max_tilt_deg", -1.0),
    ],
)
def test_settings_classes_name_the_field(cls, field, value):
    with pytest.raises(InputError, match=rf"^{cls.__name__}\.{field} must be"):
        cls(**{field: value})


def test_estimator_settings_use_the_same_rules():
    with pytest.raises(ValueError, match=r"^setting max_step_s must be > 0, not 0"):
        Settings(max_step_s=0)
    with pytest.raises(ValueError, match=r"^gyro_sampling must be one of"):
        Settings(gyro_sampling="sometimes")
