"""The 9-state SAHRS EKF (paper §3). Being written: see docs/design.md."""
