"""INS cross-monitoring and redundant-gyro voting. Being written: see docs/design.md."""
