"""``[calibration]``: the error budget of a scaling-factor calibration (docs/calibration.md).

Every field is one source of the difference between a jig-measured scaling factor and
Eq. (2.7)'s calculated one, with the magnitude the twin defends by default: the
instrument's datasheet where the thesis names one, otherwise a physical argument (given
beside each field). Random sources are one standard deviation, drawn per marker; the
systematic ones are the same for every marker of one set-up.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from twin.scene.base import _Model

NonNeg = Annotated[float, Field(ge=0.0)]


def _upto(limit: float) -> type:
    """A non-negative magnitude of at most ``limit`` (beyond it: a unit mistake)."""
    return Annotated[float, Field(ge=0.0, le=limit)]


class CalibrationBudget(_Model):
    """Magnitudes of the calibration error sources (defaults: the defended ones)."""

    jig_tilt_deg: _upto(10.0) = Field(
        default=0.1,
        description="Jig axis against the vertical, 1σ (DXL360S digital protractor: "
        "±0.1° away from 0°/90°, the thesis's check of the alignment).",
    )
    laser_linearity_fs: _upto(0.1) = Field(
        default=5e-4,
        description="Laser displacement sensor linearity, fraction of full scale (Keyence "
        "LK-G405 datasheet: ±0.05 % of F.S.).",
    )
    laser_full_scale_m: _upto(10.0) = Field(
        default=0.2, description="Its full scale (LK-G405: ±100 mm about 400 mm)."
    )
    laser_repeatability_m: _upto(0.01) = Field(
        default=2e-6, description="Its repeatability, 1σ (LK-G405 datasheet: 2 µm)."
    )
    jig_rotation_rad: _upto(0.1) = Field(
        default=1e-4,
        description="Pitch of the jig's stage over its 10 mm travel, 1σ (a manual linear "
        "stage: 50–150 µrad).",
    )
    jig_arm_m: _upto(10.0) = Field(
        default=0.035,
        description="Distance from the stage's pivot to the marker (thesis §3.3.1: 35 mm "
        "and 70 mm jigs).",
    )
    sensor_roll_deg: _upto(10.0) = Field(
        default=0.1, description="Camera roll about its axis, levelled with the protractor."
    )
    distance_std_m: _upto(10.0) = Field(
        default=0.01, description="Frontal distance camera–marker by tape, 1σ per marker."
    )
    vertical_distance_std_m: _upto(10.0) = Field(
        default=0.005, description="Vertical distance camera axis–marker, 1σ per marker."
    )
    focal_length_std: _upto(0.5) = Field(
        default=0.012,
        description="Zoom focal length against its engraving, fraction, 1σ, systematic "
        "(410 mm read on a 300–800 mm zoom ring: ±5 mm).",
    )
    distance_reference_m: float = Field(
        default=0.0,
        description="Where distances were measured from, behind the entrance pupil (m; "
        "systematic; 0 = from the pupil, as the twin's camera sits).",
    )
