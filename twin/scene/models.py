"""Validated scene model: the sections of a scene TOML file.

Every field is in SI units with the unit in its name; angles are not used (directions are
vectors). Models forbid unknown keys. Cross-field checks (focus distance beyond the focal
length, markers in front of the camera, ROI inside the sensor, mirror names) run in
:class:`Scene`'s validator and name the offending field.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Camera(_Model):
    """Camera body placement and timing."""

    position_m: Vec3 = Field(description="Lens centre in world coordinates.")
    look_at_m: Vec3 = Field(description="A point on the optical axis.")
    up: Vec3 = Field(default=(0.0, 1.0, 0.0), description="World direction shown as image up.")
    frame_rate_hz: PositiveFloat = Field(default=240.0, description="Frames per second.")
    exposure_s: PositiveFloat = Field(default=0.002, description="Exposure time per frame.")

    @model_validator(mode="after")
    def _exposure_fits(self) -> Camera:
        if self.exposure_s > 1.0 / self.frame_rate_hz:
            raise ValueError(
                f"exposure_s: {self.exposure_s} s is longer than one frame "
                f"(1/{self.frame_rate_hz:g} Hz)"
            )
        return self


class Lens(_Model):
    """Lens settings and the permissible blur used for the depth of field."""

    focal_length_m: PositiveFloat
    f_number: Annotated[float, Field(ge=1.0)]
    focus_distance_m: PositiveFloat
    permissible_blur_px: Annotated[float, Field(ge=0.0)] = Field(
        default=40.0, description="Blur-circle diameter accepted inside the depth of field."
    )
    scale_model: Literal["pinhole", "thin_lens"] = Field(
        default="pinhole",
        description="Image scale f/d (thesis Eq. 2.6) or v/d of a thin lens focused at D.",
    )

    @model_validator(mode="after")
    def _focus_beyond_f(self) -> Lens:
        if self.focus_distance_m <= self.focal_length_m:
            raise ValueError(
                f"focus_distance_m: {self.focus_distance_m} m must exceed the focal length "
                f"({self.focal_length_m} m)"
            )
        return self


class Roi(_Model):
    """Region of interest read out of the sensor (the crop that raises the frame rate)."""

    offset_px: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]] = (0, 0)
    size_px: tuple[Annotated[int, Field(gt=0)], Annotated[int, Field(gt=0)]]


class Sensor(_Model):
    """Image sensor: geometry and the 8-bit read-out."""

    resolution_px: tuple[Annotated[int, Field(gt=0)], Annotated[int, Field(gt=0)]] = Field(
        description="Full sensor width and height in pixels."
    )
    pixel_pitch_m: PositiveFloat
    roi: Roi | None = Field(default=None, description="Crop; default: the full sensor.")
    bit_depth: Literal[8, 10, 12, 16] = 8

    @model_validator(mode="after")
    def _roi_inside(self) -> Sensor:
        if self.roi is not None:
            for k, axis in enumerate(("width", "height")):
                end = self.roi.offset_px[k] + self.roi.size_px[k]
                if end > self.resolution_px[k]:
                    raise ValueError(
                        f"roi: extends to {end} px in {axis}, outside the "
                        f"{self.resolution_px[k]} px sensor"
                    )
        return self

    @property
    def roi_box(self) -> tuple[int, int, int, int]:
        """(u₀, v₀, width, height) of the read-out region."""
        if self.roi is None:
            return (0, 0, *self.resolution_px)
        return (*self.roi.offset_px, *self.roi.size_px)


class Illumination(_Model):
    """How the markers are lit."""

    kind: Literal["coaxial", "self_luminous", "daylight"] = "coaxial"
    beam_splitter: str | None = Field(
        default=None, description="Name of the mirror that folds a coaxial light onto the axis."
    )
    power_w: PositiveFloat | None = Field(default=None, description="Electrical power.")
    colour_temperature_k: PositiveFloat | None = None


class Mirror(_Model):
    """A flat mirror or plate beam splitter."""

    name: str
    kind: Literal["plate_mirror", "beam_splitter"] = "plate_mirror"
    center_m: Vec3
    normal: Vec3
    size_m: tuple[PositiveFloat, PositiveFloat]
    reflectance: Annotated[float, Field(ge=0.0, le=1.0)] = 0.95
    transmittance: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0

    @model_validator(mode="after")
    def _physical(self) -> Mirror:
        if np.linalg.norm(self.normal) == 0:
            raise ValueError("normal: must not be the zero vector")
        if self.reflectance + self.transmittance > 1.0 + 1e-9:
            raise ValueError("reflectance + transmittance exceeds 1")
        return self


class Marker(_Model):
    """A marker rigidly attached to the structure through a jig."""

    id: Annotated[int, Field(ge=0)]
    kind: Literal["corner_cube", "hollow_corner_cube", "led", "printed"] = "corner_cube"
    diameter_m: PositiveFloat
    attach_m: Vec3 = Field(description="Attachment point on the structure (world).")
    jig_offset_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="Attachment → marker centre.")
    node: str | None = Field(default=None, description="Structure node it is attached to.")
    side: Literal["right", "left", "centre"] = "right"
    view: tuple[str, ...] = Field(
        default=(), description="Mirrors the camera sees it through, in order from the camera."
    )
    fiducial: bool = Field(default=False, description="Static reference (abutment) marker.")

    @property
    def position_m(self) -> np.ndarray:
        """Marker centre at rest: attachment point plus jig offset."""
        return np.add(self.attach_m, self.jig_offset_m)


class Structure(_Model):
    """The structure the markers sit on (geometry only; dynamics come later)."""

    kind: Literal["warren_truss", "plate_girder", "custom"]
    length_m: PositiveFloat
    width_m: PositiveFloat
    height_m: PositiveFloat
    origin_m: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Front end of the lower chords, centre of the width (world).",
    )
    panels: Annotated[int, Field(gt=0)] | None = None
    deck_plates: Annotated[int, Field(ge=0)] = 0
    material: Literal["aluminium", "steel", "concrete", "composite"] = "aluminium"


class Scene(_Model):
    """A complete measurement set-up."""

    name: str
    description: str = ""
    camera: Camera
    lens: Lens
    sensor: Sensor
    illumination: Illumination = Illumination()
    mirrors: tuple[Mirror, ...] = ()
    markers: tuple[Marker, ...] = Field(min_length=1)
    structure: Structure | None = None

    def mirror(self, name: str) -> Mirror:
        """The mirror called ``name``."""
        for m in self.mirrors:
            if m.name == name:
                return m
        raise KeyError(name)

    @model_validator(mode="after")
    def _consistent(self) -> Scene:
        names = [m.name for m in self.mirrors]
        for i, name in enumerate(names):
            if name in names[:i]:
                raise ValueError(f"mirrors[{i}].name: duplicate mirror name {name!r}")
        if self.illumination.beam_splitter and self.illumination.beam_splitter not in names:
            raise ValueError(
                f"illumination.beam_splitter: no mirror named {self.illumination.beam_splitter!r}"
            )
        ids = [m.id for m in self.markers]
        for i, mid in enumerate(ids):
            if mid in ids[:i]:
                raise ValueError(f"markers[{i}].id: duplicate marker id {mid}")
        for i, mk in enumerate(self.markers):
            for j, name in enumerate(mk.view):
                if name not in names:
                    raise ValueError(f"markers[{i}].view[{j}]: no mirror named {name!r}")
        self._check_in_front()
        return self

    def _check_in_front(self) -> None:
        # Local import keeps twin.scene free of a module-level dependency on twin.optics.
        from twin.optics.mirrors import unfold_points
        from twin.optics.view import camera_model, mirror_chain

        cam = camera_model(self)
        for i, mk in enumerate(self.markers):
            virtual = unfold_points(mk.position_m, mirror_chain(self, mk))
            depth = float(cam.to_camera(virtual)[2])
            if depth <= self.lens.focal_length_m:
                raise ValueError(
                    f"markers[{i}].attach_m: marker {mk.id} lies behind the camera "
                    f"(depth {depth:.3f} m along the optical axis)"
                )
