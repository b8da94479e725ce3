"""Monte Carlo campaigns: percentiles, failed runs, local process pool and a Dask cluster."""

from __future__ import annotations

import math

import pytest

from sahrs.cli.main import main
from sahrs.errors import InputError
from sahrs.evaluation.campaign import RunOutcome, run_campaign

pytest.importorskip("sahrs.bench.simulate", reason="simulation bench not built")


def fake_run(scenario, seed, duration_s=None, calibration=None, skip_s=120.0, sensors="default"):
    """Known figures per seed; seed 3 breaks."""
    if seed == 3:
        raise RuntimeError("boom")
    figs = {"calm.rms.roll": 0.1 * seed, "calm.max.roll": 1.0 * seed, "recovery.max_s": math.inf if seed == 4 else 10.0}
    return RunOutcome(seed, figs, seed < 4, seed < 2, 0.0)


def safe_fake_run(*args, **kwargs):
    """Same contract as one_run: never raises, records the error."""
    try:
        return fake_run(*args, **kwargs)
    except RuntimeError as exc:
        return RunOutcome(args[1], {}, False, False, 0.0, f"RuntimeError: {exc}")


def test_percentiles_and_failed_runs():
    res = run_campaign("tour", 5, seed0=0, workers=1, progress=False, run=safe_fake_run)
    assert [r.seed for r in res.runs] == [0, 1, 2, 3, 4]
    assert [r.seed for r in res.failed_runs] == [3]
    p = res.percentiles(figures=("calm.rms.roll", "calm.max.roll", "recovery.max_s"))
    # runs 0, 1, 2, 4: median (higher) = 0.2, p95 and max = 0.4
    assert p["calm.rms.roll"] == pytest.approx((0.2, 0.4, 0.4))
    assert p["recovery.max_s"][2] == math.inf
    text = res.table()
    assert "seed 3 failed: RuntimeError: boom" in text
    assert "runs meeting the paper's requirements: 3/5" in text


def test_bad_arguments():
    with pytest.raises(InputError):
        run_campaign("tour", 0, progress=False)
    with pytest.raises(InputError):
        run_campaign("tour", 2, workers=0, progress=False)


def test_local_pool_two_runs(capsys, tmp_path):
    import json

    code = main(["campaign", "--scenario", "tour", "--runs", "2", "--workers", "2", "--duration", "200", "--seed0", "5",
                 "--no-progress", "--json", str(tmp_path / "c.json")])
    out = capsys.readouterr().out
    assert "campaign: scenario tour, 2 runs (0 failed to run)" in out
    assert "calm.rms.roll" in out and "ran on 2 local processes" in out
    doc = json.loads((tmp_path / "c.json").read_text())
    assert [r["seed"] for r in doc["runs"]] == [5, 6]
    assert code == (0 if all(r["paper_pass"] for r in doc["runs"]) else 1)
    p50 = doc["percentiles"]["calm.rms.roll"]["p50"]
    assert p50 in [r["figures"]["calm.rms.roll"] for r in doc["runs"]]
    assert main(["campaign", "--scenario", "nosuch", "--runs", "1"]) == 2


def test_dask_local_cluster():
    distributed = pytest.importorskip("dask.distributed", reason="Dask is an optional extra (sahrs[dask])")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = run_campaign("tour", 2, seed0=1, scheduler=cluster.scheduler_address, duration_s=200.0, progress=False)
    assert len(res.runs) == 2 and not res.failed_runs, res.table()
    assert all(r.figures["calm.rms.roll"] >= 0 for r in res.runs)
    assert "Dask cluster" in res.notes[0]


def test_unreachable_scheduler_is_a_user_error():
    pytest.importorskip("dask.distributed")
    with pytest.raises(InputError, match="cannot connect"):
        run_campaign("tour", 1, scheduler="tcp://127.0.0.1:1", progress=False, connect_timeout_s=1.0)


def test_campaign_over_the_random_sensor_family():
    res = run_campaign("level", 2, workers=1, duration_s=150.0, skip_s=60.0, sensors="random", progress=False)
    assert not res.failed_runs
    a, b = (r.figures["heading_scale"] for r in res.runs)
    assert a != b  # each seed its own member and place
