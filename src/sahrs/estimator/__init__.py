"""The SAHRS EKF (paper §3): rate propagation, five measurements, gating.

Public API::

    from sahrs.estimator import run_batch, Estimator, Settings, Status, Estimates
    est = run_batch(record.sensors, calibration, Settings())      # whole record
    for block in run_batch_blocks(record.sensors): ...            # the same, block by block
    e = Estimator(settings, calibration); fe = e.step(t, gyro_b, ...)  # one frame
    memory = gyro_bias_memory(est)                                 # the next run's gyro-bias prior
    est2 = run_batch(next_record.sensors, calibration, gyro_bias=memory)

State layout: the paper's nine (§3.1) :data:`ATT` (attitude correction, body axes),
:data:`GYRO_BIAS` (rad/s), :data:`MAG_BIAS` (nT), and :data:`AIR_BIAS` (vane biases,
lateral load-factor bias, roll-numerator scale error; zero prior sigma in the settings
gives the paper's nine-state filter). See ``docs/estimator.md``.
"""

from sahrs.estimator.driver import (
    MEASUREMENTS,
    Estimates,
    Estimator,
    FrameEstimate,
    Integrity,
    Status,
    reference_field,
    run_batch,
    run_batch_blocks,
)
from sahrs.estimator.memory import GyroBias, gyro_bias_memory
from sahrs.estimator.measurements import AIR_BIAS, ATT, GYRO_BIAS, MAG_BIAS, N_PAPER_STATES, N_STATES
from sahrs.estimator.settings import Settings

__all__ = [
    "run_batch", "run_batch_blocks", "Estimator", "Estimates", "FrameEstimate", "Status", "Integrity", "MEASUREMENTS", "Settings",
    "reference_field", "GyroBias", "gyro_bias_memory", "ATT", "GYRO_BIAS", "MAG_BIAS", "AIR_BIAS", "N_STATES", "N_PAPER_STATES",
]  # fmt: skip
