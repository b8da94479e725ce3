"""File formats: flight records, calibration files, settings, real flight logs."""
