"""The main job's summary, typed: what ``summary.json`` and ``report.html`` show.

The job (:mod:`twin.jobs.main`) fills it; :meth:`RunSummary.to_dict` serialises it at the
edge. Scores and modes keep their own types (:class:`~twin.validate.score.AxisScore`,
:class:`~twin.analysis.identify.IdentifiedMode`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from twin.analysis.identify import IdentifiedMode
from twin.validate.score import AxisScore


@dataclass(frozen=True)
class MarkerOptics:
    """Predicted against measured image of one marker."""

    id: int
    optical_path_m: float
    predicted_diameter_px: float
    measured_diameter_px: float | None
    sf_vertical_mm_per_px: float


@dataclass(frozen=True)
class OpticsSummary:
    """The layout's optics checks."""

    depth_of_field_m: tuple[float, float]
    all_in_depth_of_field: bool
    overlapping_rois: list[tuple[int, int]]
    markers: list[MarkerOptics]


@dataclass(frozen=True)
class FEMode:
    """A mode of the scene's FE model."""

    frequency_hz: float
    kind: str


@dataclass
class RunSummary:
    """Everything the main job measured, scored and identified."""

    scene: str
    frames: int
    frame_rate_hz: float
    markers: list[AxisScore]
    modes: list[IdentifiedMode]
    fe_modes: list[FEMode]
    optics: OpticsSummary
    deflection_events: list[dict]
    eq_4_1_fiducial: int | None
    problems: list[str] = field(default_factory=list)
    traffic: dict | None = None

    #: The per-marker score fields ``summary.json`` keeps.
    SCORE_FIELDS = (
        "marker",
        "axis",
        "rmse_mm",
        "max_error_mm",
        "bias_mm",
        "noise_mm",
        "rmse_px",
        "frames",
        "flagged",
        "role",
        "reason",
    )
    #: The per-mode fields ``summary.json`` keeps.
    MODE_FIELDS = (
        "frequency_hz",
        "damping_ratio",
        "direction",
        "fe_frequency_hz",
        "fe_kind",
        "mac",
    )

    def worst_rmse_mm(self) -> float | None:
        """The largest RMSE over the marker axes that have one (None when none has)."""
        values = [m.rmse_mm for m in self.markers if m.rmse_mm is not None]
        return max(values) if values else None

    def to_dict(self) -> dict:
        """The JSON form of ``summary.json``."""
        out = {
            "scene": self.scene,
            "frames": self.frames,
            "frame_rate_hz": self.frame_rate_hz,
            "markers": [{k: getattr(m, k) for k in self.SCORE_FIELDS} for m in self.markers],
            "modes": [{k: getattr(m, k) for k in self.MODE_FIELDS} for m in self.modes],
            "fe_modes": [asdict(m) for m in self.fe_modes],
            "optics": {
                "depth_of_field_m": list(self.optics.depth_of_field_m),
                "all_in_depth_of_field": self.optics.all_in_depth_of_field,
                "overlapping_rois": [list(p) for p in self.optics.overlapping_rois],
                "markers": [asdict(m) for m in self.optics.markers],
            },
            "deflection_events": self.deflection_events,
            "eq_4_1_fiducial": self.eq_4_1_fiducial,
            "problems": list(self.problems),
        }
        if self.traffic is not None:
            out["traffic"] = self.traffic
        return out
