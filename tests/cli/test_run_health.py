"""``sahrs run`` runs gyro voting and the sensor-health layer before the estimator."""

import dataclasses

import numpy as np
import pytest

from sahrs.cli.main import main


@pytest.fixture(scope="module")
def stuck_file(tmp_path_factory):
    from sahrs.bench.simulate import simulate
    from sahrs.io.record import write_record

    rec = simulate("tour", 5, duration_s=60.0)
    s = rec.sensors
    mag = np.array(s.mag_b_nT, dtype=float)
    t = np.asarray(s.time_s)
    w = (t >= 30.0) & (t <= 40.0) & np.isfinite(mag).all(axis=1)
    mag[w] = mag[np.flatnonzero(w)[0]]  # the detector stuck for 10 s
    rec = dataclasses.replace(rec, sensors=dataclasses.replace(s, mag_b_nT=mag))
    path = tmp_path_factory.mktemp("run_health") / "flight.csv"
    write_record(path, rec)
    return path


def test_run_reports_and_removes_stuck_detector(tmp_path, stuck_file, capsys):
    from sahrs.estimator import MEASUREMENTS, Status
    from sahrs.io.estimates import read_estimates

    out = tmp_path / "est.csv"
    assert main(["run", str(stuck_file), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "sensor health:" in err and "mag stuck" in err
    est = read_estimates(out)
    t = est.time_s
    mag = MEASUREMENTS.index("mag")
    inside = (t > 32.0) & (t < 40.0)
    assert np.all(est.status[inside, mag] != Status.USED)

    out2 = tmp_path / "est2.csv"
    assert main(["run", str(stuck_file), "--out", str(out2), "--no-health"]) == 0
    err = capsys.readouterr().err
    assert "sensor health:" not in err
    est2 = read_estimates(out2)
    assert np.any(est2.status[inside, mag] == Status.USED)
