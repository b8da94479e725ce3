"""False-alarm margins of the plausibility checks that need no INS attitude.

    nice -n 10 python scripts/plausibility_margins.py                   # kinematic and JSBSim flights
    nice -n 10 python scripts/plausibility_margins.py --logs ../shared/flightlogs

For each flight (kinematic scenarios with the randomized sensor family, JSBSim F-16
flights when JSBSim is installed, and the real logs of ``--logs`` through their readers
and the maps in ``docs/maps``), read without its INS attitude, prints the statistic of
each check as recorded and with the unit mistake it catches, beside the threshold
(``sahrs.io.plausibility`` and its ``airdata``), as a markdown table:

* leveled flight path (altitude, or its rate, in feet): the slope of the barometric climbs
  on those of nx, TAS and the vanes, and its correlation (refused: correlation above
  ``FLIGHT_PATH_MIN_CORRELATION`` and slope within a factor exp(``FLIGHT_PATH_FEET_TOL``)
  of 3.28);
* TAS by the turn kinematics, no magnetometer (the gyro bias fitted): the median residual
  as it is over the best scale's, the residual and the best scale (refused: ratio above
  ``TAS_GYRO_RATIO_FITTED_BIAS``, residual above ``TAS_FITTED_MIN_RESIDUAL``, best scale
  inside the searched range);
* beta by the side force: C_Y_beta / C_L_alpha and the two correlations (refused outside
  ``SIDE_FORCE_RATIO_MIN``..``SIDE_FORCE_RATIO_MAX`` where both correlations exceed
  ``SIDE_FORCE_MIN_CORRELATION``).

"-" where the record cannot tell (too few level windows, no turns, no vanes).
"""

import argparse
import dataclasses
import importlib.util
from pathlib import Path

import numpy as np

from sahrs.io import plausibility as pl
from sahrs.io.plausibility import airdata

FT = 3.28084
KNOTS = 1.943844
RAD = 1 / 57.29578
REPO = Path(__file__).resolve().parents[1]


def flight_path(s):
    alt, rate = np.asarray(s.baro_alt_m, float), np.asarray(s.baro_alt_rate_m_s, float)
    fit = pl._flight_path_leveled_fit(s, np.asarray(s.time_s, float), alt, rate, np.isfinite(alt).sum() >= 100,
                                      np.isfinite(rate).sum() >= 100)
    return "-" if fit is None else f"{fit[1]:.3f} (r {fit[2]:.2f})"


def tas(s):
    bare = dataclasses.replace(s, mag_b_nT=np.full(np.shape(s.mag_b_nT), np.nan))
    t = np.asarray(bare.time_s, float)
    res = pl._tas_residuals_gyros(bare, t, max(1, t.shape[0] // pl.MAX_SAMPLES), None)
    if res is None:
        return "-"
    res_1, res_best, k_best, _ = res
    return f"{res_1 / res_best:.2f} ({res_1:.3f} m/s^2, k {k_best:.3f})"


def side_force(s):
    fit = airdata._side_force_ratio(s)
    return "-" if fit is None else f"{fit[0]:.3g} (r {fit[1]:.2f}, {fit[2]:.2f})"


def rows(name, s):
    feet = dataclasses.replace(s, baro_alt_m=s.baro_alt_m * FT, baro_alt_rate_m_s=s.baro_alt_rate_m_s * FT)
    knots = dataclasses.replace(s, tas_m_s=s.tas_m_s * KNOTS)
    rad = dataclasses.replace(s, beta=s.beta * RAD)
    print(f"| {name} | {flight_path(s)} | {flight_path(feet)} | {tas(s)} | {tas(knots)} | {side_force(s)} "
          f"| {side_force(rad)} |", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", default=None, help="folder of the real flight logs (../shared/flightlogs)")
    ap.add_argument("--no-sim", action="store_true", help="the real logs only")
    args = ap.parse_args()
    print(f"thresholds: flight path r > {pl.FLIGHT_PATH_MIN_CORRELATION}, slope in "
          f"{3.28084 * np.exp(-pl.FLIGHT_PATH_FEET_TOL):.2f}..{3.28084 * np.exp(pl.FLIGHT_PATH_FEET_TOL):.2f}; TAS ratio > {pl.TAS_GYRO_RATIO_FITTED_BIAS}, "
          f"residual > {pl.TAS_FITTED_MIN_RESIDUAL} m/s^2; side force outside {airdata.SIDE_FORCE_RATIO_MIN}.."
          f"{airdata.SIDE_FORCE_RATIO_MAX} with r > {airdata.SIDE_FORCE_MIN_CORRELATION}\n")
    print("| flight | flight path | in feet | TAS ratio, no mag | in knots | C_Y_beta/C_L_alpha | beta in rad |")
    print("|---|---|---|---|---|---|---|")
    if not args.no_sim:
        from sahrs.bench import simulate

        for scenario, seed in (("tour", 1), ("tour", 2), ("tour", 3), ("tour", 4), ("level", 3), ("turn", 2),
                               ("climb", 5), ("roll", 6)):
            rows(f"{scenario} {seed} (random)", simulate(scenario, seed, sensors="random").sensors)
        rows("tour 1 (default)", simulate("tour", 1).sensors)
        if importlib.util.find_spec("jsbsim") is not None:
            for scenario, seed in (("calm", 1), ("hard", 1), ("mixed", 1)):
                rows(f"JSBSim {scenario} {seed}", simulate(scenario, seed).sensors)
    if args.logs:
        from sahrs.evaluation.family import _log_entries
        from sahrs.io.logs import read_log

        maps = {m.stem: str(m) for m in (REPO / "docs" / "maps").glob("*.json")}
        for name, path, cmap, why in _log_entries(Path(args.logs), maps):
            if why is None:
                rows(name, read_log(path, column_map=cmap).sensors)


if __name__ == "__main__":
    main()
