"""``--gyro-bias`` / ``--gyro-bias-out`` of ``sahrs run`` and ``sahrs replay``: the memory
written by one run is the prior of the next; bad memory files are refused in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO, simulated_flight

from sahrs.cli.main import main


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    from sahrs.io.record import write_record

    d = tmp_path_factory.mktemp("gyrobias")
    write_record(d / "flight.csv", simulated_flight("level", 2, duration_s=60.0))
    return d / "flight.csv"


def test_run_writes_the_memory_and_the_next_run_starts_from_it(record, tmp_path, capsys):
    mem = tmp_path / "memory.json"
    assert main(["run", str(record), "--out", str(tmp_path / "a.csv"), "--gyro-bias-out", str(mem)]) == 0
    assert "gyro-bias memory" in capsys.readouterr().err
    data = json.loads(mem.read_text())
    assert len(data["gyro_bias_deg_s"]) == 3 and all(s > 0 for s in data["sigma_deg_s"])
    assert data["source"] == str(record) and data["end_time_s"] > 50.0
    assert main(["run", str(record), "--out", str(tmp_path / "b.csv"), "--gyro-bias", str(mem), "--quiet"]) == 0
    from sahrs.io.estimates import read_estimates

    a, b = read_estimates(tmp_path / "a.csv"), read_estimates(tmp_path / "b.csv")
    assert not np.array_equal(a.gyro_bias_b, b.gyro_bias_b, equal_nan=True)  # the prior was used
    k = np.flatnonzero(np.isfinite(b.gyro_bias_b[:, 0]))[0]  # from its first estimate on, near the memory
    assert np.allclose(np.degrees(b.gyro_bias_b[k]), data["gyro_bias_deg_s"], atol=0.2)


@pytest.mark.parametrize("text, message", [
    ('{"gyro_bias_deg_s": [0, 0], "sigma_deg_s": [1, 1, 1]}', "three finite numbers"),
    ('{"gyro_bias_deg_s": [0, 50, 0], "sigma_deg_s": [1, 1, 1]}', "beyond the estimator's bound"),
    ("{not json", "gyro-bias file"),
])
def test_a_bad_memory_is_refused_in_one_line_and_nothing_is_written(record, tmp_path, capsys, text, message):
    bad = tmp_path / "bad.json"
    bad.write_text(text)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["run", str(record), "--out", str(tmp_path / "e.csv"), "--gyro-bias", str(bad),
                 "--gyro-bias-out", str(tmp_path / "m.json")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("sahrs: error:") and message in err[-1] and "Traceback" not in "\n".join(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_monitor_takes_the_memory(record, tmp_path, capsys):
    mem = tmp_path / "memory.json"
    assert main(["run", str(record), "--out", str(tmp_path / "a.csv"), "--gyro-bias-out", str(mem), "--quiet"]) == 0
    assert main(["monitor", str(record), "--out", str(tmp_path / "m.csv"), "--gyro-bias", str(mem), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["monitor", str(record), "--out", str(tmp_path / "n.csv"), "--gyro-bias", str(mem),
                 "--estimates", str(tmp_path / "a.csv")]) == 2  # fmt: skip
    assert "exclude each other" in capsys.readouterr().err and not (tmp_path / "n.csv").exists()


def test_memory_output_checked_before_any_work(record, tmp_path, capsys):
    assert main(["run", str(record), "--out", str(tmp_path / "e.csv"), "--gyro-bias-out",
                 str(tmp_path / "no" / "m.json")]) == 2  # fmt: skip
    assert "sahrs: error:" in capsys.readouterr().err and not (tmp_path / "e.csv").exists()
    assert main(["run", str(record), "--out", str(tmp_path / "e.csv"), "--gyro-bias-out", str(record)]) == 2
    capsys.readouterr()
    assert main(["run", str(record), "--out", str(tmp_path / "e.csv"), "--gyro-bias-out", str(tmp_path / "e.csv")]) == 2
    assert "name the same file" in capsys.readouterr().err and not (tmp_path / "e.csv").exists()


def test_the_memory_is_updated_in_place(record, tmp_path, capsys):
    mem = tmp_path / "memory.json"
    assert main(["run", str(record), "--out", str(tmp_path / "a.csv"), "--gyro-bias-out", str(mem), "--quiet"]) == 0
    first = json.loads(mem.read_text())
    assert main(["run", str(record), "--out", str(tmp_path / "b.csv"), "--gyro-bias", str(mem),
                 "--gyro-bias-out", str(mem), "--quiet"]) == 0  # fmt: skip
    assert json.loads(mem.read_text()) != first and not list(tmp_path.glob("*.tmp"))
    capsys.readouterr()


def test_attas_maneuvers_chained_through_the_memory(flightlogs, tmp_path, capsys):
    """Three ATTAS maneuvers of one flight, each replayed with the memory the one before
    wrote: the sigma stays honest (every counted frame within 3 sigma) and the chain ends
    inside the issue's ATTAS targets (roll rms <= 1.5, max <= 4; pitch rms <= 1, max <= 3)."""
    cmap = REPO / "docs" / "maps" / "dlr-attas.json"
    prev = None
    for name in ("fAttasRud1.mat", "fAttasElv2.mat", "fAttasElv1.mat"):
        mem = tmp_path / f"{name}.json"
        args = ["replay", str(flightlogs / "dlr-attas" / name), "--map", str(cmap), "--json", "--gyro-bias-out", str(mem)]
        assert main(args + (["--gyro-bias", str(prev)] if prev else [])) == 0
        out = json.loads(capsys.readouterr().out)
        assert json.loads(mem.read_text())["end_time_s"] > 0.0
        prev = mem
    # in place, as `sahrs run` allows it
    assert main(["replay", str(flightlogs / "dlr-attas" / "fAttasRud1.mat"), "--map", str(cmap),
                 "--gyro-bias", str(prev), "--gyro-bias-out", str(prev)]) == 0  # fmt: skip
    capsys.readouterr()
    e = out["errors_deg"]
    assert e["roll"]["rms_deg"] <= 1.5 and e["roll"]["max_deg"] <= 4.0, e["roll"]
    assert e["pitch"]["rms_deg"] <= 1.0 and e["pitch"]["max_deg"] <= 3.0, e["pitch"]

    from sahrs.estimator import gyro_bias_memory
    from sahrs.evaluation.replay import replay
    from sahrs.io.gyrobias import read_gyro_bias
    from sahrs.io.logs import read_log

    r = replay(read_log(flightlogs / "dlr-attas" / "fAttasElv1.mat", column_map=cmap),
               gyro_bias=read_gyro_bias(tmp_path / "fAttasElv2.mat.json"))
    counted = np.asarray(r.counted, bool)
    for j, a in enumerate(("roll", "pitch")):
        z = np.abs(r.error_series[counted, j]) / np.asarray(getattr(r.estimates, f"{a}_sigma"))[counted]
        assert np.all(z <= 3.0), (a, float(z.max()))
    assert gyro_bias_memory(r.estimates) is not None
