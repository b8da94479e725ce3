"""Magnetic detector calibration (paper §5). Being written: see docs/design.md."""
