"""IGRF-14 geomagnetic model (paper §4). Being written: see docs/design.md."""
