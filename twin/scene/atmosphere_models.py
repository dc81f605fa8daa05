"""``[atmosphere]``: optical turbulence (heat haze) along the camera's lines of sight."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from twin.scene.base import _Model

NonNeg = Annotated[float, Field(ge=0.0)]
#: Cn² (m^-2/3) from none to 1e-10, a hundred times the strongest optical turbulence
#: measured near hot ground (~1e-12): a larger value is a unit mistake.
Cn2 = Annotated[float, Field(ge=0.0, le=1e-10)]

#: Documented conditions (Cn² near the ground, m^-2/3): night, overcast day, sunny asphalt.
CONDITIONS_CN2 = {"night": 1e-16, "overcast": 1e-15, "sunny": 1e-13}


class TurbulenceLayer(_Model):
    """Extra turbulence over part of the path (distances from the camera along it)."""

    from_m: NonNeg = Field(description="Start of the layer, m from the camera's lens.")
    to_m: Annotated[float, Field(gt=0.0)] = Field(description="End of the layer, m.")
    cn2_m23: Cn2 = Field(description="Its Cn² (m^-2/3), added to the background.")

    @model_validator(mode="after")
    def _ordered(self) -> TurbulenceLayer:
        if not self.to_m > self.from_m:
            raise ValueError(f"to_m: {self.to_m} must exceed from_m ({self.from_m})")
        return self


class Atmosphere(_Model):
    """Kolmogorov turbulence: a constant Cn² plus layers, carried by a crosswind."""

    enabled: bool = Field(default=True, description="Off: no turbulence at all.")
    cn2_m23: Cn2 = Field(
        default=0.0,
        description="Background Cn² along the whole path (m^-2/3): night 1e-16, overcast "
        "1e-15, sunny asphalt 1e-13 (at most 1e-10).",
    )
    layers: tuple[TurbulenceLayer, ...] = Field(
        default=(),
        description="Extra layers, e.g. the hot air over the lighting device near the lens.",
    )
    crosswind_m_s: float = Field(
        default=2.0, description="Wind across the line of sight, horizontal (m/s)."
    )
    vertical_wind_m_s: float = Field(
        default=0.0, description="Vertical air motion across the line of sight (m/s)."
    )
    outer_scale_m: Annotated[float, Field(gt=0.0)] | None = Field(
        default=None,
        description="Outer scale L₀ of the turbulence (m); none = Kolmogorov (infinite). "
        "Near the ground it is of the order of the height above it.",
    )
    wavelength_m: Annotated[float, Field(gt=0.0)] = Field(
        default=0.55e-6, description="Wavelength for r₀ and the short-exposure blur."
    )
    method: Literal["modes", "phase_screens"] = Field(
        default="modes",
        description="How the haze is drawn: 'modes' (random Fourier modes, fast, any "
        "scene) or 'phase_screens' (the reference mode: moving aotools von Kármán screens "
        "and each marker's short-exposure PSF; needs outer_scale_m, slower).",
    )
    modes: Annotated[int, Field(ge=16, le=4096)] = Field(
        default=256, description="Random Fourier modes per slab of the synthesis."
    )
    slabs: Annotated[int, Field(ge=2, le=256)] = Field(
        default=16, description="Slabs the path is cut into for the synthesis."
    )

    @model_validator(mode="after")
    def _screens_need_outer_scale(self) -> Atmosphere:
        if self.method == "phase_screens" and self.outer_scale_m is None:
            raise ValueError(
                "outer_scale_m: method 'phase_screens' needs a finite outer scale (the "
                "Kolmogorov phase covariance diverges), e.g. 2.0"
            )
        return self

    @property
    def outer_scale(self) -> float:
        """L₀ in m (inf for Kolmogorov)."""
        return float("inf") if self.outer_scale_m is None else self.outer_scale_m

    @property
    def active(self) -> bool:
        """Whether there is any turbulence to draw."""
        return self.enabled and (self.cn2_m23 > 0 or any(x.cn2_m23 > 0 for x in self.layers))
