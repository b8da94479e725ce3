"""Accuracy requirements: the paper's (§6) and our targets (issue 4), as data.

Each :class:`Requirement` names one figure of an evaluation (``figure``, a key of
:meth:`sahrs.evaluation.EvaluationResult.figures`), its limit, and where it comes from.
The paper's requirements decide the exit status of ``sahrs evaluate``; the targets are
shown beside them.

Paper, §6 ("The accuracy requirements ... were defined as")
    calm maneuvering: rms <= 2 deg roll and pitch, <= 5 deg heading; max <= 10 deg roll
    and heading, <= 5 deg pitch. Hard maneuvering: max <= 30 deg roll, <= 20 deg pitch.
Targets (issue 4, errors counted from 120 s after start-up)
    calm: rms <= 0.4 roll, 0.5 pitch, 1.0 heading; max <= 1.5 roll, 1.0 pitch, 2.5
    heading (heading figures scaled by 18000 nT / H where the horizontal field H is
    weaker). Hard: max <= 6 roll, 3 pitch, and the attitude error as one rotation angle
    <= 6 deg where Euler angles are undefined (near vertical flight); back inside the
    calm maxima <= 60 s after each hard segment; consistency: normalized error rms in
    [0.25, 2] for roll, pitch and heading (:mod:`sahrs.evaluation.consistency`).

Where Euler roll and heading are undefined (near vertical flight) they are not counted;
the rotation-angle error stands in for them. For the paper's hard-maneuver roll limit the
same substitution is made (rotation angle <= 30 deg there): the paper requires the
attitude to be right through any maneuver ("the gimbal limit problem ... is
non-existent") but states no separate figure.
"""

from __future__ import annotations

from dataclasses import dataclass

from sahrs.evaluation.consistency import LOWER, UPPER

__all__ = [
    "Requirement",
    "PAPER",
    "TARGETS",
    "REQUIREMENTS",
    "HEADING_FIELD_REF_NT",
    "requirements_for",
    "calm_maxima_deg",
]

#: Horizontal field (nT) above which the heading targets hold unscaled (issue 4).
HEADING_FIELD_REF_NT = 18000.0


@dataclass(frozen=True)
class Requirement:
    """One accuracy requirement.

    Attributes
    ----------
    figure : str
        Key of the evaluated figure, e.g. ``"calm.rms.roll"``, ``"hard.max.rotation_vertical"``,
        ``"recovery.max_s"``, ``"consistency.roll"``.
    limit : float
        Upper limit (deg, or s for recovery, or dimensionless for consistency).
    source : str
        ``"paper"`` (§6, decides the exit status) or ``"target"`` (issue 4).
    text : str
        One-line human description for tables.
    lower : float or None
        Lower limit, for two-sided figures (consistency), else None.
    heading_scaled : bool
        The limit is multiplied by ``max(1, 18000 nT / H)`` (heading targets).
    unit : str
        ``"deg"``, ``"s"`` or ``""``.
    """

    figure: str
    limit: float
    source: str
    text: str
    lower: float | None = None
    heading_scaled: bool = False
    unit: str = "deg"

    def limit_for(self, heading_scale: float) -> float:
        """The limit after heading scaling (``heading_scale >= 1``)."""
        return self.limit * heading_scale if self.heading_scaled else self.limit


PAPER: tuple[Requirement, ...] = (
    Requirement("calm.rms.roll", 2.0, "paper", "calm rms roll"),
    Requirement("calm.rms.pitch", 2.0, "paper", "calm rms pitch"),
    Requirement("calm.rms.heading", 5.0, "paper", "calm rms heading"),
    Requirement("calm.max.roll", 10.0, "paper", "calm max roll"),
    Requirement("calm.max.pitch", 5.0, "paper", "calm max pitch"),
    Requirement("calm.max.heading", 10.0, "paper", "calm max heading"),
    Requirement("hard.max.roll", 30.0, "paper", "hard max roll"),
    Requirement("hard.max.pitch", 20.0, "paper", "hard max pitch"),
    Requirement("hard.max.rotation_vertical", 30.0, "paper", "hard max rotation angle, near vertical"),
)

TARGETS: tuple[Requirement, ...] = (
    Requirement("calm.rms.roll", 0.4, "target", "calm rms roll"),
    Requirement("calm.rms.pitch", 0.5, "target", "calm rms pitch"),
    Requirement("calm.rms.heading", 1.0, "target", "calm rms heading", heading_scaled=True),
    Requirement("calm.max.roll", 1.5, "target", "calm max roll"),
    Requirement("calm.max.pitch", 1.0, "target", "calm max pitch"),
    Requirement("calm.max.heading", 2.5, "target", "calm max heading", heading_scaled=True),
    Requirement("hard.max.roll", 6.0, "target", "hard max roll"),
    Requirement("hard.max.pitch", 3.0, "target", "hard max pitch"),
    Requirement("hard.max.rotation_vertical", 6.0, "target", "hard max rotation angle, near vertical"),
    Requirement("recovery.max_s", 60.0, "target", "back inside calm maxima after hard", unit="s"),
    Requirement("consistency.roll", UPPER, "target", "normalized error rms roll", lower=LOWER, unit=""),
    Requirement("consistency.pitch", UPPER, "target", "normalized error rms pitch", lower=LOWER, unit=""),
    Requirement("consistency.heading", UPPER, "target", "normalized error rms heading", lower=LOWER, unit=""),
)

REQUIREMENTS: tuple[Requirement, ...] = PAPER + TARGETS


def requirements_for(source: str) -> tuple[Requirement, ...]:
    """The requirements of one source: ``"paper"``, ``"target"`` or ``"all"``."""
    if source == "paper":
        return PAPER
    if source == "target":
        return TARGETS
    if source == "all":
        return REQUIREMENTS
    raise ValueError(f"unknown requirement source {source!r}")


def calm_maxima_deg(heading_scale: float = 1.0) -> dict[str, float]:
    """The targets' calm maxima per axis (deg): the band a recovery must get back into."""
    out = {}
    for req in TARGETS:
        parts = req.figure.split(".")
        if parts[0] == "calm" and parts[1] == "max":
            out[parts[2]] = req.limit_for(heading_scale)
    return out
