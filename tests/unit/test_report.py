"""The HTML report: self-contained, atomic, and rendered by a real browser (headless Chromium)."""

from __future__ import annotations

import dataclasses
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
from sahrs.evaluation.report import Section, build_report, calibration_section, page_figures, table_section, write_report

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
    rec.meta["trajectory"] = {"maneuvers": [
        {"name": "Cruise", "segment": "calm", "start_s": 0.0, "end_s": 120.0},
        {"name": "Turn", "segment": "calm", "start_s": 120.0, "end_s": 290.0},
        {"name": "Setup", "segment": "hard", "start_s": 290.0, "end_s": 300.0},
        {"name": "HardTurn", "segment": "hard", "start_s": 300.0, "end_s": 340.0},
        {"name": "Cruise", "segment": "calm", "start_s": 340.0, "end_s": 600.0},
    ]}
    rec.meta["sensors"] = {"name": "synthetic", "gyro": {"bias_sigma_deg_s": 1.0, "rate_hz": None},
                           "mag": {"noise_nT": 30.0, "scale_max": 0.05}}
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
    assert len(imgs) >= 8  # comparison, profile, Figures 1-3 analogues, errors, biases, measurements
    for text in ("Flight profile and maneuvers", "Roll: sahrs estimate", "Pitch: sahrs estimate",
                 "Heading: sahrs estimate", "calm rms roll", "±1σ", "sensor error budget", "deg/s",
                 "magnetic detector calibration", "comparison with common AHRS filters", "peer &lt;x&gt;",
                 "monitor alarms and faults", "INS roll disagrees", "not installed", "measurements used and rejected"):
        assert text in html, text
    assert (report_dir.parent / "evaluation.json").exists()


def check_figures(html: str, *, at_least: int = 1) -> list:
    """Every figure numbered in page order, titled, with a caption that does not repeat its title."""
    figs = page_figures(html)
    assert len(figs) >= at_least
    assert [n for n, _, _ in figs] == [f"Figure {k}." for k in range(1, len(figs) + 1)]
    for number, title, caption in figs:
        assert title and caption, (number, title, caption)
        t, c = title.lower(), caption.lower()
        assert t not in c and c not in t, f"{number} caption repeats its title {title!r}: {caption!r}"
        assert not c.startswith(t[: max(12, len(t) // 2)]), f"{number} caption starts like its title"
    return figs


def test_captions_do_not_repeat_titles(report_dir):
    html = report_dir.read_text(encoding="utf-8")
    figs = check_figures(html, at_least=8)
    titles = [t for _, t, _ in figs]
    assert titles[0] == "Flight profile and maneuvers"  # right after the summary
    assert "Rotation-angle and roll error of each filter" in titles  # the comparison, after the errors per segment
    assert "hard turn" not in titles  # maneuver labels are in the figure, not its title


def test_page_figures_reads_number_title_and_caption():
    page = ('<figure><img alt="T one" src="x"><figcaption><span class="fignum">Figure 1.</span> how to '
            "read <b>it</b></figcaption></figure>")
    assert page_figures(page) == [("Figure 1.", "T one", "how to read it")]


def test_consistency_shows_the_band_it_is_judged_by(report_dir):
    html = report_dir.read_text(encoding="utf-8")
    assert "0.5–2 required" not in html
    table = html[html.index('class="consistency"'):]
    table = table[: table.index("</table>")]
    assert "accepted" in table and "N<sub>eff</sub>" in table
    rows = re.findall(r"<tr><td class=\"l\">(roll|pitch|heading)</td><td>([\d.]+)</td><td>([\d.]+)</td>"
                      r"<td>([\d.]+)–([\d.]+)</td><td>([\d.]+)–([\d.]+)", table)
    assert len(rows) == 3
    for axis, value, n_eff, lo, hi, lower, upper in rows:
        assert float(lower) <= min(0.25, float(lo)) + 0.01 and float(upper) >= max(2.0, float(hi)) - 0.01


def test_calibration_section_is_an_engineering_table():
    cal = Calibration(np.r_[123.456789012345, -40.0, 300.0, 0.0123456789, -0.02, 0.005, np.radians(0.5), np.zeros(5)],
                      np.eye(12) * 1e-6, kind="inflight",
                      provenance={"flight": "f1", "previous": None, "noise_model": {"anomaly_sigma_nT": 54.1234567891},
                                  "settings": {"field_range_nT": [5000.0, 150000.0]}})
    body = calibration_section(cal).body
    text = re.sub(r"<[^>]+>", " ", body)
    assert "None" not in text and "{" not in text and "..." not in text
    assert not re.search(r"\d\.\d{7,}", text)  # no 15-digit floats
    assert "123.5" in text and "12.35" in text and "10⁻³" in text and "nT" in text
    assert "0.500" in text  # the misalignment x7 as an angle (deg)
    assert "noise_model.anomaly_sigma_nT" in text and "54.12" in text and "5000, 150000" in text


def test_continuous_angles_show_the_counted_error_without_false_jumps():
    from sahrs.evaluation.plots import continuous_angles

    t = np.linspace(0.0, 20.0, 2001)
    truth = np.radians(179.5 + 2.0 * np.sin(t))  # roll around +-180: wraps many times
    est = truth + np.radians(0.3)
    wrapped = lambda a: np.angle(np.exp(1j * a))  # noqa: E731
    ref_d, est_d = continuous_angles(wrapped(truth), wrapped(est - np.radians(360.0)), low_deg=-180.0)
    ok = np.isfinite(ref_d) & np.isfinite(est_d)
    assert ok.mean() > 0.98  # the lines break only where the reference crosses +-180
    assert np.allclose(est_d[ok] - ref_d[ok], 0.3, atol=1e-9)
    assert np.all(np.abs(np.diff(ref_d[ok])) < 1.0) or np.nanmax(np.abs(np.diff(ref_d))) < 1.0
    assert np.all((ref_d[ok] >= -180.0) & (ref_d[ok] < 180.0))
    # heading on 0-360: 359.9 against 0.1 is 0.2 apart
    ref_h, est_h = continuous_angles(np.radians([359.9, 359.9]), np.radians([0.1, 0.1]), low_deg=0.0)
    assert np.allclose(est_h - ref_h, 0.2)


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
    shot = tmp_path / "shot.png"  # kept in the pytest tmp dir as the test's artefact
    run = subprocess.run(flags + ["--window-size=1200,2400", f"--screenshot={shot}", url],
                         capture_output=True, text=True, timeout=120)
    full = tmp_path / "full-page.png"
    subprocess.run(flags + ["--window-size=1200,16000", f"--screenshot={full}", url],
                   capture_output=True, text=True, timeout=120)
    print(f"screenshots: {shot} {full}")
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
    from sahrs.data import FlightRecord, InsData
    from sahrs.evaluation.report import monitor_section

    from sahrs.rotation import dcm_from_euler, rotvec_from_dcm

    rec = synthetic_record(hard=(), ins=True)
    t = rec.sensors.time_s
    est = full_estimates(rec)
    # gyros that measure the attitude's motion plus the bias the SAHRS estimates (a healthy
    # SAHRS moves with its bias-corrected gyros)
    C = dcm_from_euler(rec.ins.roll, rec.ins.pitch, rec.ins.heading)
    gyro = est.gyro_bias_b.copy()
    gyro[1:] += rotvec_from_dcm(np.swapaxes(C[:-1], -1, -2) @ C[1:]) / np.diff(t)[:, None]
    rec = FlightRecord(dataclasses.replace(rec.sensors, gyro_b=gyro), ins=rec.ins)
    step = np.where(t > 300.0, np.radians(8.0), 0.0)  # the INS roll steps by 8 deg at 300 s
    ins = InsData(rec.ins.roll + step, rec.ins.pitch, rec.ins.heading, rec.ins.valid)
    sec = monitor_section(est, FlightRecord(rec.sensors, ins=ins))
    assert sec is not None and "INS declared FAILED" in sec.body and "300." in sec.body
    text = re.sub(r"<img[^>]*>", "", sec.body)  # the timeline figure is base64 data
    assert "t=" not in text  # event descriptions without their "t= ... s" prefix
    assert 'alt="INS − SAHRS differences against the monitor&#x27;s thresholds (alarms dashed, INS declared failed' \
        in sec.body
    quiet = monitor_section(est, rec)  # the INS agrees: no alarm, and the title names only what is drawn
    assert "No alarm: wherever an axis was compared" in quiet.body and "% of the" in quiet.body
    title = re.search(r'<img alt="([^"]*)"', quiet.body).group(1)
    assert "alarm" not in title and "fault" not in title and "failed" not in title
    assert monitor_section(est, FlightRecord(rec.sensors, truth=None)) is None
