#!/usr/bin/env python
"""Build tests/data/igrf_reference_mp.csv: IGRF-14 field at random points, computed
by an independent high-precision transliteration of the official algorithm.

Independent of ``sahrs.igrf``: this script parses the coefficient table itself and
follows the official NOAA/IAGA Fortran routine ``igrf14syn`` step by step (its
Legendre recursion with the ``p``/``q`` arrays, its order of summation, its pole
branch ``y = y + (...)*q(k)*ct`` when sin(colatitude) = 0, its geodetic-to-geocentric
conversion and rotation), but in 40-digit arithmetic (mpmath) and with the exact
constants the Fortran rounds: WGS84 a = 6378.137 km and 1/f = 298.257223563 (the
Fortran's a^2 = 40680631.6 and b^2 = 40408296.0 are rounded), pi/180 exact (the
Fortran uses 0.017453292), reference radius 6371.2 km.

The points (seeded, reproducible): uniform on the sphere, longitudes -180..180, years
1900-2030 (plus every epoch exactly, 1995-2000 where degrees 11-13 ramp in, and the
end 2030.0), heights 0-800 km (a few at 0 m exactly and at 3000 km), and the
geographic poles exactly (+-90 deg, several longitudes) and within 1e-6 deg of them.
Each row also holds the secular variation (the Fortran's isv = 1).

Run from the repository root (about 15 s):

    python scripts/build_igrf_reference.py [--points 1000] [--out tests/data/igrf_reference_mp.csv]
"""

from __future__ import annotations

import argparse
import hashlib
import random
from pathlib import Path

import mpmath as mp

REPO = Path(__file__).resolve().parents[1]
TABLE = REPO / "src" / "sahrs" / "igrf" / "data" / "igrf14coeffs.txt"
OUT = REPO / "tests" / "data" / "igrf_reference_mp.csv"
SEED = 20261212
DIGITS = 40


def read_table(path: Path):
    """Return (epochs, sets, sv): sets[e] a list of 195 coefficients in the Fortran
    order g10 g11 h11 g20 g21 h21 g22 h22 ..., zero-padded for degree-10 models."""
    epochs = None
    coef = {}
    for line in path.read_text().splitlines():
        f = line.split()
        if not f or f[0].startswith("#") or f[0] == "c/s":
            continue
        if f[0] == "g/h":
            epochs = [mp.mpf(c) for c in f[3:-1]]
            continue
        coef[(f[0], int(f[1]), int(f[2]))] = [mp.mpf(v) for v in f[3:]]
    order = []
    for n in range(1, 14):
        for m in range(0, n + 1):
            order.append(("g", n, m))
            if m:
                order.append(("h", n, m))
    sets = [[coef[k][e] for k in order] for e in range(len(epochs))]
    sv = [coef[k][-1] for k in order]
    return epochs, sets, sv


def igrf14syn_mp(isv, date, itype, alt, colat, elong, tables):
    """The official synthesis (igrf14syn), transliterated; mpmath numbers in, (x, y, z) out.

    isv 0: main field, 1: secular variation. itype 1: geodetic (alt = height km),
    2: geocentric (alt = radius km). colat, elong in degrees.
    """
    epochs, sets, sv = tables
    nmx = 13
    nc = nmx * (nmx + 2)
    kmx = (nmx + 1) * (nmx + 2) // 2
    if date < 1900 or date > 2030:
        raise ValueError("date out of range")
    if date >= epochs[-1]:
        t = date - epochs[-1]
        tc = mp.mpf(1)
        if isv == 1:
            t, tc = mp.mpf(1), mp.mpf(0)
        g_a, g_b = sets[-1], sv
    else:
        tt = (date - 1900) / 5
        ll = int(mp.floor(tt))
        t = tt - ll
        tc = 1 - t
        if isv == 1:
            tc, t = mp.mpf(-1) / 5, mp.mpf(1) / 5
        g_a, g_b = sets[ll], sets[ll + 1]
    deg = mp.pi / 180
    r = alt
    ct = mp.cos(colat * deg)
    st = mp.sin(colat * deg)
    cl = [mp.mpf(0)] * (nmx + 1)
    sl = [mp.mpf(0)] * (nmx + 1)
    cl[1] = mp.cos(elong * deg)
    sl[1] = mp.sin(elong * deg)
    cd, sd = mp.mpf(1), mp.mpf(0)
    if itype == 1:
        a = mp.mpf("6378.137")
        b = a * (1 - 1 / mp.mpf("298.257223563"))
        a2, b2 = a * a, b * b
        one = a2 * st * st
        two = b2 * ct * ct
        three = one + two
        rho = mp.sqrt(three)
        r = mp.sqrt(alt * (alt + 2 * rho) + (a2 * one + b2 * two) / three)
        cd = (alt + rho) / r
        sd = (a2 - b2) / rho * ct * st / r
        one = ct
        ct = ct * cd - st * sd
        st = st * cd + one * sd
    ratio = mp.mpf("6371.2") / r
    rr = ratio * ratio
    p = [mp.mpf(0)] * (kmx + 1)
    q = [mp.mpf(0)] * (kmx + 1)
    p[1] = mp.mpf(1)
    p[3] = st
    q[1] = mp.mpf(0)
    q[3] = ct
    x = y = z = mp.mpf(0)
    l, m, n = 1, 1, 0
    fn = gn = mp.mpf(0)
    for k in range(2, kmx + 1):
        if n < m:
            m = 0
            n = n + 1
            rr = rr * ratio
            fn = mp.mpf(n)
            gn = mp.mpf(n - 1)
        fm = mp.mpf(m)
        if m == n:
            if k != 3:
                one = mp.sqrt(1 - mp.mpf("0.5") / fm)
                j = k - n - 1
                p[k] = one * st * p[j]
                q[k] = one * (st * q[j] + ct * p[j])
                cl[m] = cl[m - 1] * cl[1] - sl[m - 1] * sl[1]
                sl[m] = sl[m - 1] * cl[1] + cl[m - 1] * sl[1]
        else:
            gmm = m * m
            one = mp.sqrt(fn * fn - gmm)
            two = mp.sqrt(gn * gn - gmm) / one
            three = (fn + gn) / one
            i = k - n
            j = i - n + 1
            p[k] = three * ct * p[i] - two * p[j]
            q[k] = three * (ct * q[i] - st * p[i]) - two * q[j]
        lm = l - 1  # 0-based index into the coefficient list
        one = (tc * g_a[lm] + t * g_b[lm]) * rr
        if m != 0:
            two = (tc * g_a[lm + 1] + t * g_b[lm + 1]) * rr
            three = one * cl[m] + two * sl[m]
            x = x + three * q[k]
            z = z - (fn + 1) * three * p[k]
            if st == 0:
                y = y + (one * sl[m] - two * cl[m]) * q[k] * ct
            else:
                y = y + (one * sl[m] - two * cl[m]) * fm * p[k] / st
            l = l + 2
        else:
            x = x + one * q[k]
            z = z - (fn + 1) * one * p[k]
            l = l + 1
        m = m + 1
    one = x
    x = x * cd + z * sd
    z = z * cd - one * sd
    return x, y, z


def points(count: int, rnd: random.Random):
    """(decimal_year, lat_deg, lon_deg, alt_m) as exact decimal strings."""
    rows = []

    def add(y, lat, lon, h):
        rows.append((f"{y:.6f}", f"{lat:.6f}", f"{lon:.6f}", f"{h:.1f}"))

    for e in range(1900, 2031, 5):  # every epoch exactly, and the end
        add(e, rnd.uniform(-89, 89), rnd.uniform(-180, 180), rnd.uniform(0, 20000))
    for lat in (90.0, -90.0):  # the geographic poles exactly
        for lon in (0.0, 15.6, -120.0, 180.0):
            for y in (1900.0, 1957.3, 1997.5, 2026.95, 2030.0):
                add(y, lat, lon, rnd.choice((0.0, 10000.0, 400000.0)))
    for s in (1.0, -1.0):  # within 1e-6 deg of the poles
        for lon in (15.6, -120.0):
            add(2026.95, s * 89.999999, lon, 10000.0)
    for _ in range(20):  # degrees 11-13 ramping in
        add(rnd.uniform(1995, 2000), _lat(rnd), rnd.uniform(-180, 180), rnd.uniform(0, 800000))
    for _ in range(6):
        add(rnd.uniform(1900, 2030), _lat(rnd), rnd.uniform(-180, 180), 0.0)
        add(rnd.uniform(1900, 2030), _lat(rnd), rnd.uniform(-180, 180), 3000000.0)
    while len(rows) < count:
        add(rnd.uniform(1900, 2030), _lat(rnd), rnd.uniform(-180, 180), rnd.uniform(0, 800000))
    return rows


def _lat(rnd):
    return float(mp.degrees(mp.asin(rnd.uniform(-1, 1))))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=1000)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    mp.mp.dps = DIGITS
    tables = read_table(TABLE)
    digest = hashlib.sha256(TABLE.read_bytes()).hexdigest()
    rows = points(args.points, random.Random(SEED))
    lines = [
        "# IGRF-14 reference values: scripts/build_igrf_reference.py (mpmath, "
        f"{DIGITS} digits, exact WGS84 constants), transliteration of the official igrf14syn",
        f"# coefficient table sha256 {digest}; seed {SEED}; geodetic NED, nT and nT/yr",
        "decimal_year,lat_deg,lon_deg,alt_m,X_nT,Y_nT,Z_nT,X_rate_nT_yr,Y_rate_nT_yr,Z_rate_nT_yr",
    ]
    for i, (ys, las, los, hs) in enumerate(rows):
        date, lat, lon, h = (mp.mpf(v) for v in (ys, las, los, hs))
        colat = 90 - lat
        x, y, z = igrf14syn_mp(0, date, 1, h / 1000, colat, lon, tables)
        dx, dy, dz = igrf14syn_mp(1, date, 1, h / 1000, colat, lon, tables)
        vals = ",".join(mp.nstr(v, 15, min_fixed=-30, max_fixed=30) if abs(v) > 0 else "0.0" for v in (x, y, z, dx, dy, dz))
        lines.append(f"{ys},{las},{los},{hs},{vals}")
        if (i + 1) % 50 == 0:
            print(f"{i + 1}/{len(rows)} points", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(args.out)
    print(f"wrote {args.out} ({len(rows)} points)")


if __name__ == "__main__":
    main()
