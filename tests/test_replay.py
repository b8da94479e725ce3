"""``sahrs replay``: real logs end to end through the estimator, and bad input.

Bounds on the errors are the measured figures of docs/real-flights.md with a margin,
justified there: they are not the estimator's simulated targets (the reference is the
autopilot's own estimate, and these are UAV sensors).
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from sahrs.cli.main import main
from sahrs.io import logs

LOGS = {
    "ardupilot-mat": "arduplane-testlog2.mat",
    "px4-text": "px4-fixedwing-2014",
    "onspeed-csv": "onspeed-vac-decel-run.csv",
}


def _estimator():
    import sahrs.estimator as est

    if not hasattr(est, "run_batch"):
        pytest.skip("sahrs.estimator.run_batch not available yet")
    return est


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------- bad input


def test_missing_log_is_one_line_exit_2(capsys, tmp_path):
    code, out, err = run_cli(capsys, "replay", str(tmp_path / "missing.mat"))
    assert code == 2
    assert err.startswith("sahrs: error: log not found") and err.count("\n") == 1
    assert "Traceback" not in err


def test_wrong_format_is_one_line_exit_2(capsys, flightlogs):
    code, _, err = run_cli(capsys, "replay", str(flightlogs / LOGS["ardupilot-mat"]), "--format", "px4-text")
    assert code == 2 and "not a folder" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", str(flightlogs / LOGS["px4-text"]), "--format", "onspeed-csv")
    assert code == 2 and "is a folder" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "replay", str(flightlogs / LOGS["ardupilot-mat"]), "--format", "onspeed-csv")
    assert code == 2 and "not a text csv" in err and err.count("\n") == 1


def test_unrecognized_file_and_bad_options(capsys, tmp_path, flightlogs):
    junk = tmp_path / "junk.csv"
    junk.write_text("a,b\n1,2\n")
    code, _, err = run_cli(capsys, "replay", str(junk))
    assert code == 2 and "unrecognized log format" in err and err.count("\n") == 1
    log = str(flightlogs / LOGS["onspeed-csv"])
    code, _, err = run_cli(capsys, "replay", log, "--max-pitch-deg", "120")
    assert code == 2 and "--max-pitch-deg" in err
    code, _, err = run_cli(capsys, "replay", log, "--out", str(tmp_path / "no" / "such" / "est.csv"))
    assert code == 2 and "output folder does not exist" in err
    assert not (tmp_path / "no").exists()
    with pytest.raises(SystemExit) as exc:
        main(["replay", log, "--format", "ulog"])
    assert exc.value.code == 2


# --------------------------------------------------------------------------- end to end


@functools.lru_cache(maxsize=None)
def _replay(path: str, **kw):
    from sahrs.cli.replay import replay

    return replay(logs.read_log(path), **kw)


def test_replay_as_recorded_reports_what_it_could_use(flightlogs):
    """Faithful replay: no alpha/beta -> no air-data pitch or load-factor roll is formed."""
    est = _estimator()
    res = _replay(str(flightlogs / LOGS["ardupilot-mat"]))
    assert res.frames == len(res.estimates.time_s)
    for group in ("pitch", "roll"):
        assert res.usage[group].get("used", 0) == 0
    assert any("angle of attack" in n for n in res.notes)
    assert set(res.usage) == set(est.MEASUREMENTS)
