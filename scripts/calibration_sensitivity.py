"""How the in-flight calibration depends on its anomaly model: the tables of
docs/calibration.md section 2 ("How the two were chosen", "Robustness").

    python scripts/calibration_sensitivity.py [--part settings,crust,places,flights]

* settings: the potential-field solve's two noise levels (``potential_sigma_factor``,
  ``potential_noise_nT_sqrt_s``) on ten calm flights that are not acceptance flights
  (seeds 100-109) and on the acceptance flights (0-9), and the sequential filter alone;
* crust: calm flights (seeds 0-2) over a different crustal anomaly;
* places: the default crust at four other places (seeds 0-1);
* flights: maneuvering flights (mixed, hard; seeds 1-3).

Figures per set: the calibration error (calibrated minus perfectly calibrated reading,
nT rms of the vector length; min-max over the set) and the largest and rms normalized
parameter error. The bench's ``uncalibrated`` detector, one installation per seed
(``unit_seed = 1000 + seed``), as in scripts/calibration_acceptance.py. 5-6 minutes.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from sahrs.bench import simulate
from sahrs.bench.anomaly import AnomalyConfig
from sahrs.bench.sensors import SensorConfig
from sahrs.calibration import Calibration, CalibrationSettings, calibrate_inflight

PARTS = ("settings", "crust", "places", "flights")


def config(seed, anomaly=None):
    base = SensorConfig.preset("uncalibrated")
    cfg = dataclasses.replace(base, mag=dataclasses.replace(base.mag, unit_seed=1000 + seed))
    return cfg if anomaly is None else dataclasses.replace(cfg, anomaly=anomaly)


def figures(rec, settings):
    """(calibration error nT, normalized errors (12,), stored)."""
    res = calibrate_inflight(rec, settings=settings)
    p = np.array(rec.meta["true_calibration"])
    mag = rec.sensors.mag_b_nT
    ok = np.all(np.isfinite(mag), axis=1)
    err = res.calibration.apply(mag[ok]) - Calibration(p, np.eye(12)).apply(mag[ok])
    z = (res.calibration.params - p) / np.sqrt(np.diag(res.calibration.covariance))
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), z, res.stored


def summary(rows):
    cal = [r[0] for r in rows]
    z = np.array([r[1] for r in rows])
    stored = sum(r[2] for r in rows)
    return (f"{min(cal):3.0f}-{max(cal):3.0f} nT, max |z| {np.abs(z).max():4.2f}, rms z {np.sqrt(np.mean(z**2)):4.2f}"
            f" ({stored}/{len(rows)} stored)")


def settings_part():
    variants = [
        ("potential field, factor 1.5, R 180 nT per 10 Hz reading", dict(potential_sigma_factor=1.5)),
        ("potential field, factor 1.5, R 250 nT", dict(potential_sigma_factor=1.5, potential_noise_nT_sqrt_s=250 * 0.1**0.5)),
        ("potential field, factor 2.0, R 180 nT (default)", {}),
        ("potential field, factor 2.0, R 250 nT", dict(potential_noise_nT_sqrt_s=250 * 0.1**0.5)),
        ("potential field, factor 2.0, R 300 nT", dict(potential_noise_nT_sqrt_s=300 * 0.1**0.5)),
        ("default, but 800 waves", dict(potential_waves=800)),
        ("default, but wavelengths 5-1000 km", dict(potential_wavelength_km=(5.0, 1000.0))),
        ("default, but the prior sigma twice as large (factor 4.0)", dict(potential_sigma_factor=4.0)),
        ("sequential filter alone (Gauss-Markov anomaly states)", dict(potential_field=False)),
    ]
    for label, seeds in (("seeds 100-109 (tuning)", range(100, 110)), ("seeds 0-9 (acceptance)", range(10))):
        recs = [simulate("calm", s, duration_s=1200.0, sensors=config(s)) for s in seeds]
        print(f"\n{label}")
        for name, kw in variants:
            print(f"  {name:58s} {summary([figures(r, CalibrationSettings(**kw)) for r in recs])}", flush=True)


def compare(label, recs):
    pf = summary([figures(r, CalibrationSettings()) for r in recs])
    seq = summary([figures(r, CalibrationSettings(potential_field=False)) for r in recs])
    print(f"  {label:40s} potential field {pf} | sequential alone {seq}", flush=True)


def crust_part():
    print("\ncalm flights, seeds 0-2, over another crust")
    for label, a in (("300 nT, 4-40 km", AnomalyConfig(rms_nT=300, min_wavelength_km=4, max_wavelength_km=40)),
                     ("150 nT, 30-1000 km", AnomalyConfig(rms_nT=150, min_wavelength_km=30, max_wavelength_km=1000)),
                     ("50 nT, 8-120 km", AnomalyConfig(rms_nT=50))):
        compare(label, [simulate("calm", s, duration_s=1200.0, sensors=config(s, a)) for s in range(3)])


def places_part():
    print("\ncalm flights, seeds 0-1, the default crust at other places")
    recs = [simulate("calm", s, duration_s=1200.0, sensors=config(s), lat_deg=la, lon_deg=lo)
            for la, lo in ((5.0, 100.0), (35.0, -117.0), (69.0, 20.0), (-34.0, 151.0)) for s in (0, 1)]
    compare("5N 100E, 35N 117W, 69N 20E, 34S 151E", recs)


def flights_part():
    print("\nmaneuvering flights, seeds 1-3")
    for scenario in ("mixed", "hard"):
        compare(scenario, [simulate(scenario, s, sensors=config(s)) for s in (1, 2, 3)])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default=",".join(PARTS), help="comma-separated: " + ", ".join(PARTS))
    args = ap.parse_args()
    parts = [p.strip() for p in args.part.split(",") if p.strip()]
    bad = [p for p in parts if p not in PARTS]
    if bad:
        ap.error(f"unknown part {bad[0]!r}; choose from {', '.join(PARTS)}")
    t0 = time.time()
    for p in parts:
        globals()[f"{p}_part"]()
    print(f"\ntotal {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
