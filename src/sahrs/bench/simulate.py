"""One call from a scenario name to a complete simulated flight record.

``simulate("calm", seed=3)`` flies the scenario (JSBSim for ``calm``, ``hard``,
``mixed``, ``long``; the analytic generator of :mod:`sahrs.bench.kinematic` for
``level``, ``turn``, ``climb``, ``roll``, ``ground-swing``, ``tour``), then applies the
sensor error models of :mod:`sahrs.bench.sensors`. The seed drives every random draw:
the trajectory's (start heading, maneuvers, wind) and each sensor's errors.
``sensors="random"`` draws the whole sensor set and the place from the seed instead
(:mod:`sahrs.bench.family`).
"""

from __future__ import annotations

from sahrs.bench import kinematic
from sahrs.bench.sensors import SensorConfig, load_sensor_config, simulate_sensors
from sahrs.bench.trajectory import Trajectory
from sahrs.data import FlightRecord
from sahrs.errors import InputError

__all__ = ["simulate", "fly", "JSBSIM_SCENARIOS", "KINEMATIC_SCENARIOS", "SCENARIOS"]

JSBSIM_SCENARIOS = ("calm", "hard", "mixed", "long", "hard-start")
DEFAULT_LAT_DEG, DEFAULT_LON_DEG = 58.4, 15.6
"""Start position when none is given (Linkoping)."""
KINEMATIC_SCENARIOS = tuple(kinematic.SCENARIOS)
SCENARIOS = JSBSIM_SCENARIOS + KINEMATIC_SCENARIOS
MAX_DURATION_S = 86_400.0
"""Longest flight simulated (24 h; 2.6 million frames at 30 Hz)."""


def _check_scenario(scenario: str) -> None:
    if scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {scenario!r}; choose from {', '.join(SCENARIOS)}")


def fly(
    scenario: str,
    seed: int,
    *,
    duration_s: float | None = None,
    lat_deg: float = 58.4,
    lon_deg: float = 15.6,
    progress=False,
) -> Trajectory:
    """The truth trajectory of a scenario (JSBSim or kinematic), without sensors."""
    _check_scenario(scenario)
    _check_seed(seed)
    if duration_s is not None and not 0 < duration_s <= MAX_DURATION_S:
        raise InputError(f"duration must be > 0 s and at most {MAX_DURATION_S:g} s (24 h), got {duration_s:g}")
    if not -90.0 <= lat_deg <= 90.0:
        raise InputError(f"latitude {lat_deg} deg outside [-90, 90]")
    if not -180.0 <= lon_deg <= 360.0:
        raise InputError(f"longitude {lon_deg} deg outside [-180, 360]")
    if scenario in JSBSIM_SCENARIOS:
        from sahrs.bench import jsbsim_flight

        traj = jsbsim_flight.fly(
            scenario, seed, duration_s=duration_s, lat_deg=lat_deg, lon_deg=lon_deg, progress=progress
        )
    else:
        traj = kinematic.fly_kinematic(scenario, seed, duration_s=duration_s, lat_deg=lat_deg, lon_deg=lon_deg)
    import numpy as np

    if not np.all(np.abs(traj.lat) < np.pi / 2):
        raise InputError(
            f"the {scenario} flight from latitude {lat_deg:g} deg reaches a pole (the geomagnetic model's "
            "frame is undefined there); start further from it"
        )
    return traj


def _check_seed(seed) -> None:
    import numbers

    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {seed!r}")


def simulate(
    scenario: str,
    seed: int,
    *,
    duration_s: float | None = None,
    lat_deg: float | None = None,
    lon_deg: float | None = None,
    date="2026-06-01",
    sensors: SensorConfig | str = "default",
    faults=None,
    progress=False,
) -> FlightRecord:
    """Fly a scenario and simulate its sensors: a complete flight record.

    Parameters
    ----------
    scenario : str
        JSBSim: ``calm``, ``hard``, ``mixed``, ``long``, ``hard-start``; kinematic:
        ``level``, ``turn``, ``climb``, ``roll``, ``ground-swing``, ``tour``.
    seed : int
        Drives every random draw (trajectory and sensors).
    duration_s : float, optional
        Default: the scenario's own length.
    lat_deg, lon_deg : float, optional
        Start position (deg). Default: the family member's place for a family, else
        58.4 N, 15.6 E.
    date : str 'YYYY-MM-DD' or datetime.date
        Flight date (geomagnetic model).
    sensors : SensorConfig or str
        A preset (``default``, ``uncalibrated``, ``triplex``, ``ideal``), a JSON file, a
        configuration, or a sensor family (``random``: the errors, rates and place drawn
        from ``seed``, :mod:`sahrs.bench.family`; recorded in ``meta["family"]``).
    faults : sequence of sahrs.bench.faults.Fault (or their dicts), optional
        Faults to inject after the sensor simulation (INS, gyro channels, magnetic
        detector, air data; docs/monitor.md). Their labels per frame go to
        ``meta["fault"]`` and the ``fault`` column of the written record.
    progress : bool or callable
        Progress bar for the JSBSim flight (``True``: tqdm when installed).

    Returns
    -------
    FlightRecord
        With ``ins`` and ``truth``; ``meta["trajectory"]`` holds the scenario's meta
        (achieved ranges under ``"ranges"``).

    Raises
    ------
    sahrs.errors.InputError
        Unknown scenario or preset, bad sensor file, out-of-range argument, bad date.
    """
    _check_scenario(scenario)
    _check_seed(seed)
    from sahrs.bench.family import draw_member, is_family

    member = draw_member(seed, sensors) if is_family(sensors) else None
    if member is not None:
        config = member.config
        lat_deg = member.lat_deg if lat_deg is None else lat_deg
        lon_deg = member.lon_deg if lon_deg is None else lon_deg
    else:
        config = load_sensor_config(sensors)  # fail fast, before a long flight
    lat_deg = DEFAULT_LAT_DEG if lat_deg is None else lat_deg
    lon_deg = DEFAULT_LON_DEG if lon_deg is None else lon_deg
    if faults is not None:
        from sahrs.bench.faults import faults_from_json

        faults = tuple(faults_from_json([f if isinstance(f, dict) else f.to_dict() for f in faults]))
    from sahrs.igrf import VALID_SPAN, decimal_year_from_date

    try:
        year = decimal_year_from_date(date)
    except InputError as exc:
        raise InputError(f"date {date!r}: {exc}") from None
    except ValueError:
        raise InputError(f"date {date!r}: expected YYYY-MM-DD") from None
    if not VALID_SPAN[0] <= year <= VALID_SPAN[1]:
        raise InputError(f"date {date!r}: outside the span of the geomagnetic model, {VALID_SPAN[0]:g}-{VALID_SPAN[1]:g}")
    traj = fly(scenario, seed, duration_s=duration_s, lat_deg=lat_deg, lon_deg=lon_deg, progress=progress)
    record = simulate_sensors(traj, config, seed, date=date)
    record.meta["scenario"] = scenario
    record.meta["start_lat_deg"], record.meta["start_lon_deg"] = float(lat_deg), float(lon_deg)
    if member is not None:
        record.meta["family"] = member.to_dict()
    if faults:
        from sahrs.bench.faults import apply_faults

        record = apply_faults(record, faults, seed)
    return record
