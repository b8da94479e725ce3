"""run_batch runs the frames block by block (bounded input/output records): the
estimates are those of one block over the whole record, bit for bit; run_batch_blocks
hands out the same estimates block by block."""

import dataclasses

import numpy as np
from conftest import simulated_flight

from sahrs.calibration import Calibration
from sahrs.estimator import driver, run_batch


def _one_block(sensors, calibration=None):
    """The kernel over every frame at once (the authority for the blocked run)."""
    from sahrs.estimator import ekf, state

    settings = driver.Settings()
    cal = driver._cal_record(calibration, settings)
    inp = driver._inputs(sensors, driver.reference_field(sensors, settings), calibration, cal)
    out = np.empty(len(sensors), state.OUTPUT)
    ekf.run_frames(inp, driver._params(settings), cal, state.new_state(), out,
                   state.new_work())
    return out


def test_blocks_equal_one_block(monkeypatch):
    sensors = simulated_flight("tour", 11, duration_s=300.0).sensors
    cal = Calibration(params=np.r_[30.0, -20.0, 10.0, 0.01, 0.0, 0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 0.005],
                      covariance=np.eye(12) * 1e-6)
    for calibration in (None, cal):
        out = _one_block(sensors, calibration)
        for frames in (1000, 4097, len(sensors)):  # blocks that do not divide the record, and one block
            monkeypatch.setattr(driver, "_BATCH_FRAMES", frames)
            est = run_batch(sensors, calibration)
            for name, field in driver._FLOAT_OUTPUTS:
                np.testing.assert_array_equal(getattr(est, name), out[field], err_msg=f"{name}, blocks of {frames}")
            np.testing.assert_array_equal(est.aligned, out["aligned"] == 1.0)
            np.testing.assert_array_equal(est.status, out["status"].astype(np.int8))
            np.testing.assert_array_equal(est.integrity, out["integrity"].astype(np.int8))
            np.testing.assert_array_equal(est.time_s, sensors.time_s)
            assert all(f.name in {n for n, _ in driver._FLOAT_OUTPUTS} | {"time_s", "aligned", "status", "integrity"}
                       for f in dataclasses.fields(est))
            blocks = list(driver.run_batch_blocks(sensors, calibration))
            assert [len(b) for b in blocks] == [min(frames, len(sensors) - i) for i in range(0, len(sensors), frames)]
            for f in dataclasses.fields(est):
                np.testing.assert_array_equal(np.concatenate([getattr(b, f.name) for b in blocks]),
                                              getattr(est, f.name), err_msg=f"{f.name}, run_batch_blocks of {frames}")
    empty = list(driver.run_batch_blocks(dataclasses.replace(sensors, **{
        f.name: getattr(sensors, f.name)[:0] for f in dataclasses.fields(sensors)
        if isinstance(getattr(sensors, f.name), np.ndarray)})))
    assert [len(b) for b in empty] == [0]


def test_estimates_blocks_cut_the_rows_in_order():
    sensors = simulated_flight("tour", 11, duration_s=60.0).sensors
    est = run_batch(sensors)
    blocks = list(est.blocks(700))
    assert [len(b) for b in blocks] == [700, 700, len(est) - 1400]
    np.testing.assert_array_equal(np.concatenate([b.roll for b in blocks]), est.roll)
    assert [len(b) for b in est.rows(slice(0, 0)).blocks(700)] == [0]
