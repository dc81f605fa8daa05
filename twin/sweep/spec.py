"""Sweep files (TOML): a base scene, the parameters to vary, the scores to collect.

Example::

    base_scene = "cc_truss"          # a path (relative to the sweep file) or a shipped name
    kind = "render"                  # render → track → score, or "optics" (fast path)
    marker = 4                       # the base scene's marker that is studied
    scores = ["rmse_mm", "blur_px", "diameter_px"]

    [grid]                           # every combination
    distance_m = [5, 10, 20, 40]
    blur_px = [0, 10, 20, 40]

    [random]                         # plus `samples` random draws of these (uniform)
    samples = 0
    seed = 0
    [random.ranges]
    f_number = [11, 32]
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

#: Named parameters a case understands (SI units), what they set and the physical range a
#: value must lie in (inclusive; refused outside it, naming the parameter).
PARAMETER_RANGES = {
    "distance_m": ("marker distance along the optical axis", 0.1, 1e4),
    "f_number": ("lens F-number", 0.5, 256.0),
    "focus_distance_m": ("lens focus distance", 0.1, 1e5),
    "focal_length_m": ("lens focal length", 1e-3, 10.0),
    "blur_px": (
        "blur at the marker; sets the focus distance in front of it [Eq. (3.4) inverted]",
        0.0,
        1e3,
    ),
    "marker_diameter_m": ("marker diameter", 1e-4, 10.0),
    "read_noise_e": ("sensor read noise (electrons)", 0.0, 1e4),
    "radiance": ("illumination radiance (relative)", 1e-9, 1e6),
    "exposure_s": ("exposure time", 1e-7, 10.0),
    "amplitude_m": ("amplitude of the vertical test motion", 1e-7, 1.0),
    "cn2_m23": ("turbulence strength Cn² along the path (m^-2/3; 0: none)", 0.0, 1e-10),
    "crosswind_m_s": ("crosswind carrying the turbulence across the line of sight", -100.0, 100.0),
}
PARAMETERS = {k: v[0] for k, v in PARAMETER_RANGES.items()}
#: The most cases one sweep may hold (counted before any is built).
MAX_CASES = 100_000

#: Scores a case returns.
SCORES = {
    "blur_px": "blur-circle diameter at the marker, Eq. (3.4)",
    "apparent_diameter_px": "predicted apparent diameter, Eq. (3.5)",
    "sf_mm_per_px": "vertical scaling factor at the marker",
    "in_dof": "marker inside the depth of field of the scene's permissible blur",
    "predicted_peak_dn": "predicted plateau brightness",
    "predicted_resolution_mm": "planner's resolution, mean over sub-pixel placements",
    "focus_distance_m": "focus distance used",
    "diameter_px": "measured binarised diameter, Eq. (3.8)",
    "peak_dn": "brightest pixel read out",
    "saturated": "1 where the image reached the sensor's saturation level (then no error "
    "figure: NaN, 'saturated' on the map)",
    "rmse_mm": "RMSE of the tracked displacement against the truth",
    "rmse_px": "the same in pixels",
    "bias_mm": "mean error",
    "max_error_mm": "largest |error|",
    "weighted_rmse_mm": "RMSE of the intensity-weighted centroid",
}
OPTICS_SCORES = (
    "blur_px",
    "apparent_diameter_px",
    "sf_mm_per_px",
    "in_dof",
    "predicted_peak_dn",
    "predicted_resolution_mm",
    "focus_distance_m",
)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RandomSpec(_Model):
    """Random cases: ``samples`` uniform draws of each range, combined with the grid."""

    samples: Annotated[int, Field(ge=0, le=MAX_CASES)] = 0
    seed: Annotated[int, Field(ge=0)] = 0
    ranges: dict[str, tuple[Value, Value]] = Field(default_factory=dict)

    @field_validator("ranges")
    @classmethod
    def _known(cls, v: dict) -> dict:
        for k, (lo, hi) in v.items():
            _check_param(k, lo, hi)
            if not hi >= lo:
                raise ValueError(f"{k}: upper bound {hi} below lower bound {lo}")
        return v


def _check_param(name: str, *values: float) -> None:
    if name not in PARAMETERS:
        raise ValueError(f"{name}: unknown parameter (known: {', '.join(PARAMETERS)})")
    _, lo, hi = PARAMETER_RANGES[name]
    for v in values:
        if not lo <= v <= hi:
            raise ValueError(f"{name}: {v:g} is outside the physical range [{lo:g}, {hi:g}]")


#: A parameter value: a finite number written as one (a string, a boolean, NaN: refused).
Value = Annotated[float, Field(strict=True, allow_inf_nan=False)]


class SweepSpec(_Model):
    """A parameter study over one marker of a base scene."""

    base_scene: str = Field(description="Scene path (relative to the sweep file) or name.")
    kind: Literal["render", "optics"] = "render"
    marker: int = Field(default=0, description="Id of the base scene's marker to study.")
    scores: tuple[str, ...] = ("rmse_mm", "blur_px", "diameter_px")
    frames: Annotated[int, Field(ge=4)] = 40
    amplitude_m: Annotated[float, Field(gt=0)] = 0.5e-3
    spp: Annotated[int, Field(ge=1)] = 64
    threshold: Annotated[float, Field(gt=0)] = 10.0
    peak_dn: Annotated[float, Field(gt=0)] | None = Field(
        default=None, description="Scale the illumination so the predicted peak is this (DN)."
    )
    seed: int = 0
    grid: dict[str, tuple[Value, ...]] = Field(default_factory=dict)
    random: RandomSpec = Field(default_factory=RandomSpec)

    @field_validator("grid")
    @classmethod
    def _grid_known(cls, v: dict) -> dict:
        for k, vals in v.items():
            _check_param(k, *vals)
            if not vals:
                raise ValueError(f"{k}: needs at least one value")
        return v

    @model_validator(mode="after")
    def _bounded(self) -> SweepSpec:
        n = self.case_count
        if n > MAX_CASES:
            raise ValueError(
                f"grid × random: {n:.3g} cases is beyond the {MAX_CASES:,} a sweep may hold "
                "(split the study, or sample it at random)"
            )
        return self

    @property
    def case_count(self) -> int:
        """How many cases :meth:`cases` will give (counted, not built)."""
        n = math.prod(len(v) for v in self.grid.values())
        r = self.random
        return n * (r.samples if r.samples and r.ranges else 1)

    @field_validator("scores")
    @classmethod
    def _scores_known(cls, v: tuple) -> tuple:
        for s in v:
            if s not in SCORES:
                raise ValueError(f"{s}: unknown score (known: {', '.join(SCORES)})")
        return v

    def cases(self) -> list[dict[str, float]]:
        """Every case's parameters: the grid's product, times the random draws."""
        names = list(self.grid)
        grid = [
            dict(zip(names, combo, strict=True))
            for combo in itertools.product(*(self.grid[n] for n in names))
        ] or [{}]
        r = self.random
        if not r.samples or not r.ranges:
            return [{k: float(v) for k, v in g.items()} for g in grid]
        rng = np.random.default_rng(r.seed)
        draws = [
            {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in r.ranges.items()}
            for _ in range(r.samples)
        ]
        return [{**{k: float(v) for k, v in g.items()}, **d} for g in grid for d in draws]

    @property
    def varied(self) -> list[str]:
        return [*self.grid, *(self.random.ranges if self.random.samples else {})]


def case_id(params: dict[str, float]) -> str:
    """Stable identifier of a case (its parameters, rounded to 12 significant digits)."""
    text = json.dumps({k: float(f"{v:.12g}") for k, v in sorted(params.items())})
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def load_sweep(path: str | os.PathLike[str]) -> tuple[SweepSpec, Path]:
    """Read a sweep file; returns the spec and the base scene's resolved path.

    Raises
    ------
    SceneError
        One line naming the file, the field and the reason.
    """
    from twin.fileio import read_toml
    from twin.scene.io import format_validation_error, resolve_scene_path

    p = Path(path)
    data = read_toml(p, "sweep file")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise format_validation_error(str(p), exc) from None
    local = p.parent / spec.base_scene
    scene_path = local if local.is_file() else resolve_scene_path(spec.base_scene)
    return spec, scene_path
