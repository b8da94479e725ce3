"""The HTML report: self-contained, atomic, and rendered by a real browser (headless Chromium)."""

from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from test_evaluation import noisy_estimates, synthetic_record

from sahrs.calibration import Calibration
from sahrs.evaluation import evaluate
from sahrs.evaluation.report import Section, build_report, table_section, write_report

pytest.importorskip("matplotlib", reason="the report needs matplotlib (sahrs[plot])")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass(frozen=True)
class FullFakeEstimates:
    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    roll_sigma: np.ndarray
    pitch_sigma: np.ndarray
    heading_sigma: np.ndarray
    gyro_bias_b: np.ndarray
    mag_bias_b_nT: np.ndarray
    status: np.ndarray
    nis: np.ndarray


def full_estimates(record, seed=3):
    e = noisy_estimates(record)
    rng = np.random.default_rng(seed)
    n = len(e.time_s)
    rise = (1 - np.exp(-e.time_s / 60.0))[:, None]
    gb = np.radians([0.5, -0.3, 0.8]) * rise
    mb = np.array([50.0, -20.0, 10.0]) * rise
    st = np.zeros((n, 3), np.int8)
    st[1::3, 0] = 1  # magnetometer at 10 Hz
    st[e.time_s < 20] = 6
    st[(e.time_s > 300) & (e.time_s < 340), 2] = 2
    st[rng.random(n) < 0.01, 1] = 3
    nis = rng.chisquare(1, size=(n, 3))
    return FullFakeEstimates(e.time_s, e.roll, e.pitch, e.heading, e.roll_sigma, e.pitch_sigma, e.heading_sigma,
                             gb, mb, st, nis)


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    rec = synthetic_record()
    est = full_estimates(rec)
    res = evaluate(est, rec, name="synthetic")
    peer = evaluate(noisy_estimates(rec, std=(0.5 * np.pi / 180 * 30, 0.01, 0.1)), rec, name="peer")
    cal = Calibration(np.r_[120.0, -40.0, 300.0, 0.01, -0.02, 0.005, np.zeros(6)], np.eye(12) * 1e-4, kind="inflight",
                      provenance={"flight": "synthetic", "duration_s": 600.0})
    alarms = table_section("monitor alarms and faults", ["time (s)", "alarm"], [(312.5, "INS roll disagrees by 7 deg")])
    sections = build_report(est, rec, res, calibration=cal, comparison={"sahrs": res, "peer <x>": peer},
                            comparison_notes=("peer y skipped: not installed",), extra_sections=[alarms])
    out = tmp_path_factory.mktemp("report") / "rep"
    page = write_report(out, sections, title="test report", files={"evaluation.json": "{}"})
    return page


def test_report_is_self_contained(report_dir):
    html = report_dir.read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>")
    # nothing fetched from elsewhere: every image is a data URI, no external script/style
    assert not re.search(r'(src|href)="(https?:|//)', html)
    assert "<script" not in html
    imgs = re.findall(r'<img alt="[^"]*" src="data:image/png;base64,', html)
    assert len(imgs) >= 6  # Figures 1-3, errors, biases, measurements
    for text in ("Figure 1. Roll", "Figure 2. Pitch", "Figure 3. Heading", "calm rms roll", "±1σ",
                 "magnetic detector calibration", "comparison with common AHRS filters", "peer &lt;x&gt;",
                 "monitor alarms and faults", "INS roll disagrees", "not installed", "measurements used and rejected"):
        assert text in html, text
    assert (report_dir.parent / "evaluation.json").exists()


def test_report_folder_is_written_atomically(tmp_path):
    out = tmp_path / "rep"
    write_report(out, [Section("a", "<p>first</p>")], title="t")
    assert "first" in (out / "index.html").read_text()
    with pytest.raises(FileNotFoundError):
        write_report(out, [Section("a", "<p>second</p>")], title="t", files={"no/such/dir.txt": "x"})
    assert "first" in (out / "index.html").read_text()  # old report kept whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # no temporary left behind


@pytest.mark.browser
def test_report_renders_in_headless_chromium(report_dir, tmp_path):
    if CHROMIUM is None:
        pytest.skip("headless Chromium not found (apt-get install chromium): browser rendering not checked")
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-dev-shm-usage", "--no-first-run", "--hide-scrollbars", f"--user-data-dir={tmp_path / 'profile'}"]
    url = report_dir.resolve().as_uri()
    dom = subprocess.run(flags + ["--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert 'class="requirements"' in dom.stdout and "calm rms roll" in dom.stdout
    shot = tmp_path / "shot.png"
    run = subprocess.run(flags + ["--window-size=1200,2400", f"--screenshot={shot}", url],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and shot.exists(), run.stderr[-2000:]
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    assert img.shape[0] >= 2000 and img.shape[1] >= 1100
    assert img.std() > 0.05  # not blank
    # the plots were decoded and drawn: the estimate's blue line (#1f77b4) is on the page
    blue = np.all(np.abs(img - np.array([0x1F, 0x77, 0xB4]) / 255.0) < 0.06, axis=-1)
    assert blue.sum() > 500
    # and the green PASS badge of the header (#2a9d45)
    green = np.all(np.abs(img - np.array([0x2A, 0x9D, 0x45]) / 255.0) < 0.06, axis=-1)
    assert green.sum() > 200
    Path(tmp_path / "profile").exists()


def test_status_bins_show_rejections_over_no_sample():
    from sahrs.evaluation.plots import status_bins

    st = np.array([[1, 0], [1, 1], [0, 1], [1, 3], [1, 1], [1, 1]])
    assert status_bins(st, 3).tolist() == [[1, 0], [0, 3], [1, 1]]
    assert status_bins(st, 100).shape == (6, 2)


def test_monitor_section_lists_ins_alarms():
    pytest.importorskip("sahrs.monitor.ins_monitor", reason="INS monitor not built")
    from sahrs.data import FlightRecord, InsData
    from sahrs.evaluation.report import monitor_section

    rec = synthetic_record(hard=(), ins=True)
    est = full_estimates(rec)
    t = rec.sensors.time_s
    step = np.where(t > 300.0, np.radians(8.0), 0.0)  # the INS roll steps by 8 deg at 300 s
    ins = InsData(rec.ins.roll + step, rec.ins.pitch, rec.ins.heading, rec.ins.valid)
    sec = monitor_section(est, FlightRecord(rec.sensors, ins=ins))
    assert sec is not None and "INS declared FAILED" in sec.body and "300." in sec.body
    text = re.sub(r"<img[^>]*>", "", sec.body)  # the timeline figure is base64 data
    assert "t=" not in text  # event descriptions without their "t= ... s" prefix
    assert 'alt="INS monitor timeline"' in sec.body
    assert monitor_section(est, FlightRecord(rec.sensors, truth=None)) is None
