"""``sahrs igrf``: the IGRF-14 field at one point, or for every row of a CSV file.

One point::

    sahrs igrf --lat-deg 58.4 --lon-deg 15.6 --alt-m 3000 --date 2026-12-12

prints X, Y, Z, H, F, D, I and their annual rates of change. A batch::

    sahrs igrf --points in.csv --out out.csv

reads the columns ``decimal_year, lat_deg, lon_deg, alt_m`` (others are passed through
as text) and writes them back with ``X_nT, Y_nT, Z_nT, F_nT, D_deg, I_deg`` added. A bad
row (latitude beyond +-90, empty or NaN cell, year out of span, missing column, text
where a number belongs) stops the run with one line naming the row and the column, exit
status 2, and no output file.
"""

from __future__ import annotations

import math

_IN_COLUMNS = ("decimal_year", "lat_deg", "lon_deg", "alt_m")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "igrf",
        help="IGRF-14 geomagnetic field (X Y Z H F D I and rates) at a point or for a CSV of points",
        description=(
            "IGRF-14 main field in geodetic North-East-Down at a point (geodetic WGS84 latitude, "
            "longitude, height above the ellipsoid), with its annual rate of change; or, with "
            "--points/--out, for every row of a CSV file. Valid 1900.0-2030.0."
        ),
    )
    p.add_argument("--lat-deg", type=float, metavar="DEG", help="geodetic latitude, degrees (-90..90)")
    p.add_argument("--lon-deg", type=float, metavar="DEG", help="longitude, degrees east")
    p.add_argument("--alt-m", type=float, default=0.0, metavar="M",
                   help="height above the WGS84 ellipsoid, metres (default 0)")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--date", metavar="YYYY-MM-DD", help="date YYYY-MM-DD (or YYYY-MM-DDTHH:MM:SS)")
    when.add_argument("--year", type=float, metavar="YEAR", help="decimal year, e.g. 2026.95")
    p.add_argument("--points", metavar="POINTS.csv", help="input CSV with columns decimal_year, lat_deg, lon_deg, alt_m")
    p.add_argument("--out", metavar="FIELD.csv", help="output CSV for --points (written only when every row is valid)")
    p.add_argument(
        "--allow-extrapolation",
        action="store_true",
        help="accept dates after 2030.0 up to 2035.0 (secular variation extrapolated; reduced accuracy)",
    )
    p.set_defaults(func=handler)


def handler(args) -> int:
    from sahrs.errors import InputError

    if args.points is not None:
        if args.lat_deg is not None or args.lon_deg is not None or args.date or args.year is not None:
            raise InputError("--points takes positions and dates from the file: drop --lat-deg/--lon-deg/--date/--year")
        if not args.out:
            raise InputError("--points needs --out (the output CSV)")
        from sahrs.io.atomic import check_output

        check_output(args.out, inputs=(args.points,))
        return _batch(args.points, args.out, args.allow_extrapolation)
    if args.out:
        raise InputError("--out is for a batch: give --points as well")
    if args.lat_deg is None or args.lon_deg is None:
        raise InputError("give --lat-deg and --lon-deg (or --points FILE --out FILE)")
    if args.date is None and args.year is None:
        raise InputError("give --date YYYY-MM-DD or --year DECIMAL_YEAR")
    return _point(args)


def _check_point(lat_deg, lon_deg, alt_m):
    from sahrs.errors import InputError
    from sahrs.igrf import MIN_ALTITUDE_M

    if not (-90.0 <= lat_deg <= 90.0):
        raise InputError(f"--lat-deg must be within -90..90; got {lat_deg:g}")
    if not math.isfinite(lon_deg):
        raise InputError(f"--lon-deg must be a finite number; got {lon_deg:g}")
    if not (MIN_ALTITUDE_M <= alt_m < math.inf):
        raise InputError(f"--alt-m must be finite and >= {MIN_ALTITUDE_M:.0f}; got {alt_m:g}")


def _dms(angle_deg: float, pos: str, neg: str) -> str:
    a = abs(angle_deg)
    d = int(a)
    m = round((a - d) * 60.0)
    if m == 60:
        d, m = d + 1, 0
    return f"{d}\N{DEGREE SIGN} {m:02d}' {pos if angle_deg >= 0 else neg}"


def _point(args) -> int:
    from sahrs import igrf

    _check_point(args.lat_deg, args.lon_deg, args.alt_m)
    if args.date is not None:
        year = igrf.decimal_year_from_date(args.date)
        when = f"{args.date} (decimal year {year:.4f})"
    else:
        year = args.year
        if not math.isfinite(year):
            from sahrs.errors import InputError

            raise InputError(f"--year must be a finite decimal year; got {year:g}")
        when = f"decimal year {year:.4f}"
    hi = igrf.EXTRAPOLATION_LIMIT if args.allow_extrapolation else igrf.VALID_SPAN[1]
    if not (igrf.VALID_SPAN[0] <= year <= hi):
        from sahrs.errors import OutOfRangeError

        hint = " (--allow-extrapolation reaches 2035.0)" if hi < year <= igrf.EXTRAPOLATION_LIMIT else ""
        raise OutOfRangeError(f"{igrf.MODEL_NAME} is defined from {igrf.VALID_SPAN[0]:.1f} to {hi:.1f}; got {year:.4f}{hint}")
    rad = math.pi / 180.0
    e = igrf.magnetic_elements(args.lat_deg * rad, args.lon_deg * rad, args.alt_m, year, allow_extrapolation=args.allow_extrapolation)
    lat = f"{abs(args.lat_deg):.4f}\N{DEGREE SIGN} {'N' if args.lat_deg >= 0 else 'S'}"
    lon_w = (args.lon_deg + 180.0) % 360.0 - 180.0
    lon = f"{abs(lon_w):.4f}\N{DEGREE SIGN} {'E' if lon_w >= 0 else 'W'}"
    deg = "\N{DEGREE SIGN}"
    arcmin = 60.0 / rad
    lines = [
        f"{igrf.MODEL_NAME} at {lat}, {lon}, {args.alt_m:.1f} m above the WGS84 ellipsoid, {when}",
        "",
        f"{'element':<18}{'value':>14}    {'annual change':>16}",
        f"{'X  north':<18}{e.X:>11.1f} nT    {e.X_rate:>+11.1f} nT/yr",
        f"{'Y  east':<18}{e.Y:>11.1f} nT    {e.Y_rate:>+11.1f} nT/yr",
        f"{'Z  down':<18}{e.Z:>11.1f} nT    {e.Z_rate:>+11.1f} nT/yr",
        f"{'H  horizontal':<18}{e.H:>11.1f} nT    {e.H_rate:>+11.1f} nT/yr",
        f"{'F  total':<18}{e.F:>11.1f} nT    {e.F_rate:>+11.1f} nT/yr",
        f"{'D  declination':<18}{e.D / rad:>+12.4f}{deg}    {e.D_rate * arcmin:>+11.2f} '/yr   ({_dms(e.D / rad, 'E', 'W')})",
        f"{'I  inclination':<18}{e.I / rad:>+12.4f}{deg}    {e.I_rate * arcmin:>+11.2f} '/yr   ({_dms(e.I / rad, 'down', 'up')})",
    ]
    if year > igrf.VALID_SPAN[1]:
        lines += ["", f"warning: {year:.4f} is after {igrf.VALID_SPAN[1]:.1f}: extrapolated, reduced accuracy"]
    print("\n".join(lines))
    return 0


def _batch(src: str, dst: str, allow_extrapolation: bool) -> int:
    import numpy as np

    from sahrs import igrf
    from sahrs.errors import InputError, OutOfRangeError
    from sahrs.io.table import read_table, write_table

    table = read_table(src, required=_IN_COLUMNS, name="points file", columns=_IN_COLUMNS)
    n = table.n_rows
    if n == 0:
        raise InputError(f"points file {src}: no data rows")

    def fail(row, column, problem):
        raise InputError(f"points file {src}: {table.where(int(row), column)}: {problem}")

    for column in _IN_COLUMNS:
        bad = ~np.isfinite(table[column])
        if bad.any():
            fail(np.argmax(bad), column, "empty cell or not a finite number")
    lat = table["lat_deg"]
    bad = np.abs(lat) > 90.0
    if bad.any():
        i = np.argmax(bad)
        fail(i, "lat_deg", f"latitude {lat[i]:g} is beyond +-90 deg")
    alt = table["alt_m"]
    bad = alt < igrf.MIN_ALTITUDE_M
    if bad.any():
        i = np.argmax(bad)
        fail(i, "alt_m", f"height {alt[i]:g} m is below {igrf.MIN_ALTITUDE_M:.0f} m")
    year = table["decimal_year"]
    hi = igrf.EXTRAPOLATION_LIMIT if allow_extrapolation else igrf.VALID_SPAN[1]
    bad = (year < igrf.VALID_SPAN[0]) | (year > hi)
    if bad.any():
        i = np.argmax(bad)
        hint = " (--allow-extrapolation reaches 2035.0)" if not allow_extrapolation and year[i] <= igrf.EXTRAPOLATION_LIMIT else ""
        raise OutOfRangeError(
            f"points file {src}: {table.where(int(i), 'decimal_year')}: year {year[i]:g} is outside "
            f"{igrf.MODEL_NAME}'s span {igrf.VALID_SPAN[0]:.1f}-{hi:.1f}{hint}"
        )

    rad = np.pi / 180.0
    e = igrf.magnetic_elements(lat * rad, table["lon_deg"] * rad, alt, year, allow_extrapolation=allow_extrapolation)
    # Pass every input column through as written, then the results.
    text = read_table(src, name="points file", columns=table.header, strings=table.header)
    columns = {name: text[name] for name in table.header}
    out = {"X_nT": e.X, "Y_nT": e.Y, "Z_nT": e.Z, "F_nT": e.F, "D_deg": e.D / rad, "I_deg": e.I / rad}
    for name in out:
        if name in columns:
            raise InputError(f"points file {src}: it already has a column {name!r}, which the output would add")
    columns.update(out)
    decimals = {"X_nT": 4, "Y_nT": 4, "Z_nT": 4, "F_nT": 4, "D_deg": 6, "I_deg": 6}
    write_table(dst, columns, decimals)
    print(f"{igrf.MODEL_NAME}: {n} points -> {dst}")
    return 0
