"""``sahrs demo``: the README's first command, end to end."""

from __future__ import annotations

import json
import shlex

import pytest

from sahrs.cli.main import main

pytest.importorskip("matplotlib", reason="the report needs matplotlib (sahrs[plot])")


def test_demo_short_flights_calibration_not_stored(tmp_path, capsys, monkeypatch):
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
    assert {"sensors.json", "calm-flight.meta.json", "calm-estimates.csv"} <= files
    html = (tmp_path / "d" / "index.html").read_text()
    assert "calm flight: summary" in html and "hard flight: summary" in html
    check_page(html)
    # the reproduction block's commands rebuild the demo's files: the calm flight and its estimates
    from sahrs.evaluation.demo import reproduction_commands

    commands = [c for c in reproduction_commands(tmp_path / "d", s, res.calibration_stored) if not c.startswith("#")]
    work = tmp_path / "repro"
    work.mkdir()
    monkeypatch.chdir(work)
    for c in commands:
        if "calm-flight.csv" in c and c.startswith(("sahrs simulate", "sahrs run")):
            assert main(shlex.split(c)[1:]) == 0, c
    assert (work / "calm-flight.csv").read_bytes() == (tmp_path / "d" / "calm-flight.csv").read_bytes()
    assert (work / "calm-estimates.csv").read_bytes() == (tmp_path / "d" / "calm-estimates.csv").read_bytes()


def check_page(html: str) -> None:
    """What the demo's page must hold (issue 17's acceptance)."""
    from sahrs.evaluation.report import page_figures

    assert "sahrs simulate --scenario calm --seed" in html and "sahrs run calm-flight.csv" in html
    assert "version: numpy" in html and "sensor error budget" in html
    figs = page_figures(html)
    assert len(figs) >= 8
    assert [n for n, _, _ in figs] == [f"Figure {k}." for k in range(1, len(figs) + 1)]
    titles = [t for _, t, _ in figs]
    assert {"Flight profile and maneuvers — calm flight", "Flight profile and maneuvers — hard flight"} <= set(titles)
    for number, title, caption in figs:
        assert title.lower() not in caption.lower(), f"{number}: caption repeats the title {title!r}"


def test_demo_output_folder_must_exist(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "no" / "such"), "--quiet"]) == 2
    assert "output folder does not exist" in capsys.readouterr().err


@pytest.mark.acceptance
def test_demo_end_to_end(tmp_path, capsys):
    import time

    out = tmp_path / "sahrs-demo"
    t0 = time.perf_counter()
    code = main(["demo", "--out", str(out), "--quiet"])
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
    check_page((out / "index.html").read_text())
    # the printed re-run commands work on the written files, inside the demo folder
    hint = [line.split(None, 1)[1] for line in text.splitlines() if line.startswith("  sahrs ")]
    assert any(f"--out {out}/hard-estimates.csv" in h for h in hint), hint
    for h in hint[:2]:
        assert main(shlex.split(h)) == 0, h
