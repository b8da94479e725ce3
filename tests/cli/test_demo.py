"""``sahrs demo``: the README's first command, end to end."""

from __future__ import annotations

import json

import pytest

from sahrs.cli.main import main

pytest.importorskip("sahrs.bench.simulate", reason="simulation bench not built")
pytest.importorskip("matplotlib", reason="the report needs matplotlib (sahrs[plot])")


def test_demo_short_flights_calibration_not_stored(tmp_path, capsys):
    """Too short a calibration flight: the storage rule refuses it, and the demo says so and goes on."""
    from sahrs.evaluation.demo import DemoSettings, run_demo

    s = DemoSettings(calibration_s=150.0, calm_s=200.0, hard_s=200.0, compare=False)
    res = run_demo(tmp_path / "d", s, progress=False, workers=0)
    out = capsys.readouterr().out
    assert not res.calibration_stored and "NOT stored" in out and "flight too short" in out
    assert set(res.results) == {"calm", "hard"}
    files = {p.name for p in (tmp_path / "d").iterdir()}
    assert {"index.html", "evaluation.json", "calibration-flight.csv", "calm-flight.csv", "hard-flight.csv"} <= files
    assert "calibration.json" not in files  # nothing stored, nothing written
    html = (tmp_path / "d" / "index.html").read_text()
    assert "calm flight: summary" in html and "hard flight: summary" in html and "Figure 6. Heading" in html


def test_demo_output_folder_must_exist(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "no" / "such"), "--no-progress"]) == 2
    assert "output folder does not exist" in capsys.readouterr().err


@pytest.mark.acceptance
def test_demo_end_to_end(tmp_path, capsys):
    import time

    out = tmp_path / "sahrs-demo"
    t0 = time.perf_counter()
    code = main(["demo", "--out", str(out), "--no-progress"])
    seconds = time.perf_counter() - t0
    text = capsys.readouterr().out
    print(f"sahrs demo: {seconds:.1f} s wall")
    assert "in-flight calibration (paper §5): stored" in text
    assert "calm rms roll" in text and "hard max roll" in text
    assert "imufusion" in text  # the peers ran
    doc = json.loads((out / "evaluation.json").read_text())
    assert doc["calibration"]["stored"] is True
    paper_ok = all(f["paper_pass"] for f in doc["flights"].values())
    assert code == (0 if paper_ok else 1)
    assert paper_ok, text
    # the printed re-run commands work on the written files
    assert main(["evaluate", str(out / "hard-estimates.csv"), "--reference", str(out / "hard-flight.csv")]) == 0
