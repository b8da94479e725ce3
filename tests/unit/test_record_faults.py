"""Holes in the record and clock jumps (sahrs.bench.faults: record_hole, clock_jump)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import simulated_flight

from sahrs.bench.faults import Fault, apply_faults
from sahrs.errors import InputError


@pytest.fixture(scope="module")
def flight():
    return simulated_flight("tour", 2, duration_s=600.0)


def test_a_hole_removes_exactly_its_rows(flight):
    t = flight.sensors.time_s
    out = apply_faults(flight, [{"kind": "record_hole", "start_s": 180.0, "duration_s": 180.0}])
    gone = (t >= 180.0) & (t < 360.0)
    assert len(out) == len(flight) - int(gone.sum()) == len(flight) - 5400
    for arr_in, arr_out in ((flight.sensors.gyro_b, out.sensors.gyro_b), (flight.truth.roll, out.truth.roll),
                            (flight.ins.heading, out.ins.heading), (flight.sensors.mag_b_nT, out.sensors.mag_b_nT)):
        assert np.array_equal(arr_in[~gone], arr_out, equal_nan=True)
    assert np.array_equal(out.sensors.time_s, t[~gone])
    steps = np.diff(out.sensors.time_s)
    assert np.count_nonzero(steps > 1.0) == 1 and steps.max() == pytest.approx(180.0 + 1 / 30.0)
    ev = out.meta["record_events"]
    assert ev == [{"kind": "record_hole", "before_s": pytest.approx(180.0 - 1 / 30.0), "after_s": pytest.approx(360.0),
                   "rows_removed": 5400}]
    k = int(np.searchsorted(out.sensors.time_s, 360.0))
    assert out.meta["fault"][k] == "record_hole" and set(out.meta["fault"][:k]) == {""}
    assert len(out.meta["fault"]) == len(out)


def test_a_clock_jump_shifts_time_and_keeps_every_row(flight):
    t = flight.sensors.time_s
    out = apply_faults(flight, [Fault("clock_jump", 300.0)])  # default size: 300 s
    assert len(out) == len(flight)
    after = t >= 300.0
    assert np.array_equal(out.sensors.time_s[~after], t[~after])
    assert np.allclose(out.sensors.time_s[after] - t[after], 300.0, rtol=0, atol=1e-9)
    assert np.array_equal(out.sensors.gyro_b, flight.sensors.gyro_b)
    assert np.array_equal(out.truth.heading, flight.truth.heading)
    assert out.meta["record_events"][0]["after_s"] == pytest.approx(600.0)
    assert np.count_nonzero(np.diff(out.sensors.time_s) > 1.0) == 1


def test_later_faults_act_on_the_time_axis_the_earlier_ones_left(flight):
    out = apply_faults(flight, [{"kind": "clock_jump", "start_s": 100.0, "size": 300.0},
                                {"kind": "record_hole", "start_s": 500.0, "duration_s": 60.0}])
    # the hole at 500-560 s of the jumped axis is 200-260 s of the flight
    t = flight.sensors.time_s
    assert len(out) == len(flight) - int(((t >= 200.0) & (t < 260.0)).sum())
    kinds = [e["kind"] for e in out.meta["record_events"]]
    assert kinds == ["clock_jump", "record_hole"]
    assert out.meta["record_events"][1]["after_s"] == pytest.approx(560.0)


def test_other_faults_still_apply_with_record_faults(flight):
    out = apply_faults(flight, [{"kind": "mag_dropout", "start_s": 50.0, "duration_s": 20.0},
                                {"kind": "record_hole", "start_s": 300.0, "duration_s": 60.0}])
    t = out.sensors.time_s
    assert np.all(np.isnan(out.sensors.mag_b_nT[(t >= 50.0) & (t < 70.0)]))
    assert "mag_dropout" in set(out.meta["fault"])


@pytest.mark.parametrize(
    "fault, message",
    [
        ({"kind": "record_hole", "start_s": 100.0}, "duration_s .* is required"),
        ({"kind": "clock_jump", "start_s": 100.0, "size": -5.0}, "must be > 0"),
        ({"kind": "record_hole", "start_s": 0.0, "duration_s": 10.0}, "rows on both sides"),
        ({"kind": "record_hole", "start_s": 590.0, "duration_s": 100.0}, "rows on both sides"),
        ({"kind": "clock_jump", "start_s": 9000.0}, "outside the record"),
    ],
)
def test_record_fault_errors(flight, fault, message):
    with pytest.raises(InputError, match=message):
        apply_faults(flight, [fault])


def test_a_record_with_a_hole_is_written_and_read(tmp_path, flight):
    from sahrs.io.record import read_record, write_record

    out = apply_faults(flight, [{"kind": "record_hole", "start_s": 200.0, "duration_s": 120.0},
                                {"kind": "clock_jump", "start_s": 450.0}])
    path = tmp_path / "gap.csv"
    write_record(path, out)
    back = read_record(path)
    assert len(back) == len(out)
    assert np.allclose(back.sensors.time_s, out.sensors.time_s, atol=1e-6)
