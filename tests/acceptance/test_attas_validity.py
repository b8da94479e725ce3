"""The air-data blocks' validity terms on a real research jet: the DLR ATTAS maneuvers
(bank-to-bank, rudder inputs with their Dutch roll, elevator inputs), replayed through
their column map with the estimator's defaults against the INS attitude
(docs/estimator.md section 3). Skips where ``../shared`` is absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import FLIGHTLOGS

from sahrs.evaluation.family import share_within

pytestmark = pytest.mark.acceptance

CMAP = Path(__file__).resolve().parents[2] / "docs" / "maps" / "dlr-attas.json"
# the six maneuvers (AilRud1 and AilRud2 have a 30 s hole in the time column)
FILES = ("Ail1", "AilRud1", "AilRud2", "Elv1", "Elv2", "Rud1")


def _figures(folder, name, settings=None):
    """Roll/pitch rms (deg) from 10 s after the start and after a hole, and the share
    within 3 sigma."""
    from sahrs.evaluation.replay import replay
    from sahrs.io.logs import read_log

    rec = read_log(folder / f"fAttas{name}.mat", column_map=CMAP)
    res = replay(rec, profile="fighter", settings=settings)
    t = np.asarray(rec.sensors.time_s, dtype=float)
    counted = np.asarray(res.counted, dtype=bool)
    m = counted & (t >= t[0] + 10.0)
    for i in np.flatnonzero(np.diff(t) > 1.0):
        m &= ~((t >= t[i + 1]) & (t < t[i + 1] + 10.0))
    err = np.degrees(np.abs(res.error_series))
    out = {}
    for j, a in enumerate(("roll", "pitch")):
        out[f"rms.{a}"] = float(np.sqrt(np.mean(err[m, j] ** 2)))
        out[f"share3.{a}"] = share_within(res.error_series[:, j], getattr(res.estimates, f"{a}_sigma"), counted)
    return out


@pytest.fixture(scope="module")
def attas():
    folder = FLIGHTLOGS / "dlr-attas"
    if not folder.is_dir():
        pytest.skip(f"ATTAS flight-test data not found at {folder} (set SAHRS_SHARED)")
    return folder


@pytest.fixture(scope="module")
def figures(attas):
    return {name: _figures(attas, name) for name in FILES}


def test_attas_hole_is_a_time_step(attas):
    """The 30 s hole in the time column reaches the estimator as a time step (no frames
    inside it), which its supervisor bridges by re-aligning."""
    from sahrs.io.logs import read_log

    t = read_log(attas / "fAttasAilRud1.mat", column_map=CMAP).sensors.time_s
    assert np.diff(t).max() > 29.0


def test_attas_sigma_covers_the_error(figures):
    """Real logs: |error| <= 3 sigma on >= 95 % of the frames, roll and pitch."""
    for name, f in figures.items():
        assert f["share3.roll"] >= 0.95 and f["share3.pitch"] >= 0.95, (name, f)


def test_attas_roll_and_pitch_through_dutch_roll_and_pull_ups(figures):
    """Without the unsteady terms the rudder input's Dutch roll and the elevator inputs
    took the roll 4-7 deg rms off; with them every maneuver stays within 3.6 deg rms (the
    remaining error is the yaw-rate bias, weakly observable without a magnetic detector:
    0.1 deg/s is 1.3 deg of load-factor roll at 130 m/s) and the pitch within 1.3 deg,
    after the hole too."""
    for name, f in figures.items():
        assert f["rms.roll"] <= 3.6, (name, f)
        assert f["rms.pitch"] <= 1.3, (name, f)


def test_attas_the_terms_are_what_helps(attas, figures):
    """The same replay with both terms off is worse on the rudder input (Dutch roll) and the
    second elevator input (baro-derived hdot lagging in the pull-ups)."""
    from sahrs.estimator import Settings

    off = Settings(roll_unsteady_gain=0.0, pitch_baro_lag_gain=0.0)
    for name in ("Rud1", "Elv2"):
        f_off = _figures(attas, name, settings=off)
        assert f_off["rms.roll"] > figures[name]["rms.roll"] + 1.0, (name, f_off, figures[name])
