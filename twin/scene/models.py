"""Validated scene model: the sections of a scene TOML file.

Every field is in SI units with the unit in its name; angles are not used (directions are
vectors). Models forbid unknown keys. Cross-field checks (focus distance beyond the focal
length, markers in front of the camera, ROI inside the sensor, mirror names) run in
:class:`Scene`'s validator and name the offending field.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, Field, model_validator

from twin.data.vehicles import VEHICLE_CLASSES
from twin.scene.atmosphere_models import Atmosphere as Atmosphere
from twin.scene.base import Dir3 as Dir3
from twin.scene.base import PositiveFloat as PositiveFloat
from twin.scene.base import Vec3 as Vec3
from twin.scene.base import _Model
from twin.scene.calibration_models import CalibrationBudget as CalibrationBudget

# the [structure] models live in structure_models; re-exported here with the rest
from twin.scene.structure_models import BUILT_IN_MATERIALS as BUILT_IN_MATERIALS
from twin.scene.structure_models import DOF as DOF
from twin.scene.structure_models import Structure as Structure
from twin.scene.structure_models import StructureMaterial as StructureMaterial
from twin.scene.structure_models import StructureMember as StructureMember
from twin.scene.structure_models import StructureNode as StructureNode
from twin.scene.structure_models import StructureSection as StructureSection


def sensor_rate_problem(rate_hz: float, frame_rate_hz: float) -> str | None:
    """Why a contact sensor's rate cannot be sampled with the frames (None when it can):
    it must be a whole multiple or a whole divisor of the frame rate."""
    ratio = rate_hz / frame_rate_hz
    if abs(ratio - round(ratio)) < 1e-9 or abs(1 / ratio - round(1 / ratio)) < 1e-9:
        return None
    fps = f"{frame_rate_hz:g} fps"
    return f"{rate_hz:g} Hz is neither a multiple nor a divisor of the {fps} frame rate"


class Camera(_Model):
    """Camera body placement and timing."""

    position_m: Vec3 = Field(description="Lens centre in world coordinates.")
    look_at_m: Vec3 = Field(description="A point on the optical axis.")
    up: Dir3 = Field(default=(0.0, 1.0, 0.0), description="World direction shown as image up.")
    frame_rate_hz: PositiveFloat = Field(default=240.0, description="Frames per second.")
    exposure_s: PositiveFloat = Field(default=0.002, description="Exposure time per frame.")
    sway_amplitude_rad: tuple[float, float] = Field(
        default=(0.0, 0.0),
        description="Camera self-vibration: peak pitch and yaw of the camera head (radians).",
    )
    sway_frequency_hz: PositiveFloat = Field(
        default=2.0, description="Frequency of the camera sway (tripod mode)."
    )

    @model_validator(mode="after")
    def _exposure_fits(self) -> Camera:
        view = np.subtract(self.look_at_m, self.position_m)
        if not np.linalg.norm(view) > 1e-9:
            raise ValueError("look_at_m: coincides with position_m (no viewing direction)")
        cross = np.linalg.norm(np.cross(view / np.linalg.norm(view), self.up))
        if not cross > 1e-9 * np.linalg.norm(self.up):
            raise ValueError("up: parallel to the viewing direction (look_at_m − position_m)")
        if self.exposure_s > 1.0 / self.frame_rate_hz:
            raise ValueError(
                f"exposure_s: {self.exposure_s} s is longer than one frame "
                f"(1/{self.frame_rate_hz:g} Hz)"
            )
        return self


Coefficient = Annotated[float, Field(ge=-10.0, le=10.0)]
Tangential = Annotated[float, Field(ge=-0.5, le=0.5)]


class Distortion(_Model):
    """Brown–Conrady lens distortion (OpenCV's coefficients, normalised image coordinates;
    twin.optics.distortion): where the lens images a point that an ideal pinhole puts at
    (x, y). ``twin camera calibrate`` measures these."""

    k1: Coefficient = Field(default=0.0, description="Radial, r² term (barrel < 0 < pincushion).")
    k2: Coefficient = Field(default=0.0, description="Radial, r⁴ term.")
    k3: Coefficient = Field(default=0.0, description="Radial, r⁶ term.")
    p1: Tangential = Field(default=0.0, description="Tangential (decentring), first.")
    p2: Tangential = Field(default=0.0, description="Tangential (decentring), second.")


class Lens(_Model):
    """Lens settings and the permissible blur used for the depth of field."""

    focal_length_m: PositiveFloat = Field(description="Focal length f.")
    f_number: Annotated[float, Field(ge=1.0)] = Field(description="Aperture number F (≥ 1).")
    focus_distance_m: PositiveFloat = Field(description="Focus distance D (> f).")
    permissible_blur_px: Annotated[float, Field(ge=0.0)] = Field(
        default=40.0, description="Blur-circle diameter accepted inside the depth of field."
    )
    scale_model: Literal["pinhole", "thin_lens"] = Field(
        default="pinhole",
        description="Image scale f/d (thesis Eq. (2.6)) or v/d of a thin lens focused at D.",
    )
    prescription: Literal["ideal", "laikin_telephoto"] = Field(
        default="ideal",
        description="The lens that forms the images: the ideal camera (scale_model, a "
        "pillbox blur) or Laikin's telephoto traced by optiland, focused at D (its own "
        "image scale and PSFs; docs/calibration.md). Scaling factors are still calculated "
        "with scale_model, as a user would.",
    )
    distortion: Distortion | None = Field(
        default=None,
        description="Brown–Conrady distortion of the images (k1, k2, k3, p1, p2); none: an "
        "ideal pinhole.",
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

    offset_px: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]] = Field(
        default=(0, 0), description="Column and row of the ROI's top-left pixel on the sensor."
    )
    size_px: tuple[Annotated[int, Field(gt=0)], Annotated[int, Field(gt=0)]] = Field(
        description="ROI width and height in pixels."
    )


def default_gain_dn_per_e(full_well_e: float, bits: int) -> float:
    """The conversion gain that spans the full well over the full scale, (2^bits − 1) / well."""
    return (2**bits - 1) / full_well_e


def saturation_level_dn(
    full_well_e: float, gain_dn_per_e: float, dark_level_dn: float, bits: int
) -> int:
    """The highest level a pixel reaches: the full well's read-out (rounded, black level
    included) or the full scale 2^bits − 1, whichever is lower.

    Parameters
    ----------
    full_well_e : float
        Full-well capacity, e⁻.
    gain_dn_per_e : float
        Conversion gain.
    dark_level_dn : float
        Black level.
    bits : int
        Bits per pixel.

    Returns
    -------
    int
        The saturation level in DN: a pixel at or above it carries no information.
    """
    full_scale = 2**bits - 1
    return int(min(np.rint(full_well_e * gain_dn_per_e + dark_level_dn), full_scale))


class Sensor(_Model):
    """Image sensor: geometry and the 8-bit read-out."""

    resolution_px: tuple[Annotated[int, Field(gt=0)], Annotated[int, Field(gt=0)]] = Field(
        description="Full sensor width and height in pixels."
    )
    pixel_pitch_m: PositiveFloat = Field(description="Pixel size (square pixels).")
    roi: Roi | None = Field(default=None, description="Crop; default: the full sensor.")
    bit_depth: Literal[8, 10, 12, 16] = Field(default=8, description="Bits per pixel read out.")
    full_well_e: PositiveFloat = Field(default=13500.0, description="Full-well capacity, e⁻.")
    read_noise_e: Annotated[float, Field(ge=0.0)] = Field(
        default=13.0, description="Read noise RMS, e⁻ (CMOSIS CMV4000 in the Ximea MQ042)."
    )
    dark_level_dn: Annotated[float, Field(ge=0.0)] = Field(
        default=2.0, description="Black level added to every pixel, DN."
    )
    gain_dn_per_e: PositiveFloat | None = Field(
        default=None,
        description="Conversion gain, DN per e⁻; default: the full well spans the full scale "
        "(2^bits − 1) / full_well_e. A higher gain saturates at full scale before the full "
        "well, a lower one at the full well below full scale.",
    )
    electrons_per_radiance_s: PositiveFloat = Field(
        default=1.239e10,
        description="Photo-electrons per pixel per second of exposure for unit scene radiance "
        "at F/1 (pixel area, quantum efficiency and transmission together; the image "
        "irradiance then falls as 1/F²); calibrated so the direct-side corner cubes peak "
        "near 122 DN at F/32 as in Fig. 3.12.",
    )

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
    def conversion_gain_dn_per_e(self) -> float:
        """DN per photo-electron (the default spans the full well over the full scale)."""
        return self.gain_dn_per_e or default_gain_dn_per_e(self.full_well_e, self.bit_depth)

    @property
    def saturation_dn(self) -> int:
        """The level where a pixel stops responding: the full well's level or the full
        scale, whichever comes first. The one definition of "saturated" the sensor model,
        the planner, the renderer's note and the tracker share."""
        return saturation_level_dn(
            self.full_well_e, self.conversion_gain_dn_per_e, self.dark_level_dn, self.bit_depth
        )

    @property
    def roi_box(self) -> tuple[int, int, int, int]:
        """(u₀, v₀, width, height) of the read-out region."""
        if self.roi is None:
            return (0, 0, *self.resolution_px)
        return (*self.roi.offset_px, *self.roi.size_px)


class Illumination(_Model):
    """How the markers are lit."""

    kind: Literal["coaxial", "self_luminous", "daylight"] = Field(
        default="coaxial",
        description="Coaxial illuminator (corner cubes), self-luminous markers (LEDs) or daylight.",
    )
    beam_splitter: str | None = Field(
        default=None, description="Name of the mirror that folds a coaxial light onto the axis."
    )
    power_w: PositiveFloat | None = Field(default=None, description="Electrical power.")
    colour_temperature_k: PositiveFloat | None = Field(
        default=None, description="Correlated colour temperature of the source."
    )
    radiance: PositiveFloat = Field(
        default=1.0, description="Source radiance (coaxial disk, LED face or sky), relative."
    )
    background_radiance: Annotated[float, Field(ge=0.0)] = Field(
        default=0.0, description="Radiance of the scene behind the markers, same units."
    )


class Mirror(_Model):
    """A flat mirror or plate beam splitter."""

    name: str = Field(description="Name that markers' `view` lists refer to.")
    kind: Literal["plate_mirror", "beam_splitter"] = Field(
        default="plate_mirror", description="Front-surface plate mirror or plate beam splitter."
    )
    center_m: Vec3 = Field(description="Centre of the reflecting surface (world).")
    normal: Dir3 = Field(description="Surface normal (any length, not zero).")
    size_m: tuple[PositiveFloat, PositiveFloat] = Field(
        description="Width (horizontal) and height of the rectangle."
    )
    reflectance: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        default=0.95,
        description="Fraction of light reflected (default 0.95; a beam splitter's 0.5).",
    )
    transmittance: Annotated[float, Field(ge=0.0, le=1.0)] = Field(
        default=0.0,
        description="Fraction of light transmitted (default 0; a beam splitter's 0.5).",
    )

    @model_validator(mode="after")
    def _physical(self) -> Mirror:
        if self.kind == "beam_splitter":
            # a splitter left without its figures is the thesis's 50/50 plate (a plate
            # mirror's 0.95 / 0 would let no light through to the camera)
            unset = {"reflectance", "transmittance"} - self.model_fields_set
            if unset:
                self = self.model_copy(update=dict.fromkeys(unset, 0.5))
        if self.reflectance + self.transmittance > 1.0 + 1e-9:
            raise ValueError("reflectance + transmittance exceeds 1")
        return self


#: The most markers a scene may hold (as many as a tracking run takes ROIs).
MAX_MARKERS = 10_000


def first_repeat(values: list) -> int | None:
    """Index of the first value seen before in ``values`` (O(n)), or None.

    Parameters
    ----------
    values : list
        Hashable values.

    Returns
    -------
    int or None
    """
    seen: set = set()
    for i, v in enumerate(values):
        if v in seen:
            return i
        seen.add(v)
    return None


class Marker(_Model):
    """A marker rigidly attached to the structure through a jig."""

    id: Annotated[int, Field(ge=0)] = Field(description="Unique marker number.")
    kind: Literal["corner_cube", "hollow_corner_cube", "led", "printed"] = Field(
        default="corner_cube", description="Solid glass or hollow corner cube, LED, printed target."
    )
    diameter_m: PositiveFloat = Field(description="Clear aperture / emitting / target diameter Φ.")
    attach_m: Vec3 = Field(description="Attachment point on the structure (world).")
    jig_offset_m: Vec3 = Field(default=(0.0, 0.0, 0.0), description="Attachment → marker centre.")
    node: str | None = Field(default=None, description="Structure node it is attached to.")
    side: Literal["right", "left", "centre"] = Field(
        default="right", description="Side of the bridge, as seen from the camera."
    )
    view: tuple[str, ...] = Field(
        default=(), description="Mirrors the camera sees it through, in order from the camera."
    )
    fiducial: bool = Field(default=False, description="Static reference (abutment) marker.")
    mount_tilt_deg: Annotated[float, Field(ge=0.0, le=30.0)] = Field(
        default=0.0,
        description=(
            "Angle (degrees) the marker's face is turned from facing the camera, about the "
            "vertical, as mounted by hand. 0 renders it facing exactly: a solid corner cube "
            "then also returns its front face's reflection (~8 % more light than at 0.1° "
            "or more; twin.optics.retro)."
        ),
    )

    @property
    def position_m(self) -> np.ndarray:
        """Marker centre at rest: attachment point plus jig offset."""
        return np.add(self.attach_m, self.jig_offset_m)


class Vehicle(_Model):
    """One vehicle crossing the bridge as moving axle loads."""

    vehicle_class: str = Field(
        description="A Table 4.2 truck (e.g. 'three_axle_truck'), 'car' or 'kei_car'."
    )
    speed_m_s: PositiveFloat = Field(description="Constant speed.")
    lane_x_m: float = Field(description="Lateral position of the wheel-load line (world x).")
    entry_time_s: float = Field(default=0.0, description="Front axle at the start of travel.")
    direction: Literal[1, -1] = Field(default=1, description="+1 along +z, −1 along −z.")

    @model_validator(mode="after")
    def _known_class(self) -> Vehicle:
        if self.vehicle_class not in VEHICLE_CLASSES:
            raise ValueError(
                f"vehicle_class: unknown {self.vehicle_class!r} "
                f"(one of {', '.join(sorted(VEHICLE_CLASSES))})"
            )
        return self


class ContactSensor(_Model):
    """A virtual contact sensor on the structure (to check the camera, as in the thesis)."""

    name: str = Field(description="Sensor name.")
    kind: Literal["accelerometer", "laser"] = Field(
        description="Accelerometer (Fig. 2.15: RION PV-87 at 480 Hz) or laser displacement "
        "sensor (§2.4.3.1: Keyence LK-G405)."
    )
    node: str = Field(description="Structure node it is fixed to (or aims at).")
    axis: Dir3 = Field(default=(0.0, 1.0, 0.0), description="Measuring direction.")
    rate_hz: PositiveFloat = Field(
        default=480.0, description="Sample rate: an integer multiple or divisor of the frame rate."
    )
    noise_rms: Annotated[float, Field(ge=0.0)] = Field(
        default=0.0, description="White noise RMS (m/s² for accelerometers, m for lasers)."
    )


class Load(_Model):
    """The load case that drives the structure."""

    kind: Literal["none", "tap", "ambient", "traffic"] = Field(
        default="tap", description="Hand tap (ch. 2–3), ambient noise, or vehicles (ch. 4)."
    )
    duration_s: PositiveFloat = Field(default=10.0, description="Record length.")
    tap_time_s: Annotated[float, Field(ge=0.0)] = Field(default=0.5, description="Tap instant.")
    tap_force_n: float = Field(default=20.0, description="Peak tap force per node.")
    tap_duration_s: PositiveFloat = Field(default=0.005, description="Half-sine pulse length.")
    tap_nodes: tuple[str, ...] = Field(default=(), description="Tapped nodes.")
    tap_direction: Dir3 = Field(default=(0.0, -1.0, 0.0), description="Tap force direction.")
    ambient_rms_n: Annotated[float, Field(ge=0.0)] = Field(
        default=0.5, description="RMS of the white-noise force on each loaded node."
    )
    ambient_nodes_prefix: str = Field(
        default="lower_", description="Ambient forces act on nodes whose name starts so."
    )
    vehicles: tuple[Vehicle, ...] = Field(default=(), description="Vehicles (traffic).")
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = Field(
        default=0, description="Random seed of every stochastic part (0 … 2³² − 1)."
    )


class Scene(_Model):
    """A complete measurement set-up."""

    name: str = Field(description="Title shown in outputs.")
    description: str = Field(default="", description="Free text.")
    camera: Camera = Field(description="Camera placement and timing.")
    lens: Lens = Field(description="Lens settings.")
    sensor: Sensor = Field(description="Sensor geometry and read-out.")
    illumination: Illumination = Field(default=Illumination(), description="Lighting.")
    mirrors: tuple[Mirror, ...] = Field(default=(), description="Plane mirrors and splitters.")
    markers: tuple[Marker, ...] = Field(
        min_length=1,
        max_length=MAX_MARKERS,
        description=f"At least one marker (at most {MAX_MARKERS:,}: each is tracked in its own "
        "window of one sensor).",
    )
    structure: Structure | None = Field(default=None, description="The structure's geometry.")
    load: Load | None = Field(default=None, description="Load case driving the structure.")
    contact_sensors: tuple[ContactSensor, ...] = Field(
        default=(), description="Virtual accelerometers and laser displacement sensors."
    )
    calibration: CalibrationBudget = Field(
        default=CalibrationBudget(),
        description="Error budget of the scaling-factor calibration (docs/calibration.md).",
    )
    atmosphere: Atmosphere | None = Field(
        default=None, description="Optical turbulence along the lines of sight (heat haze)."
    )

    def mirror(self, name: str) -> Mirror:
        """The mirror called ``name``."""
        for m in self.mirrors:
            if m.name == name:
                return m
        raise KeyError(name)

    @model_validator(mode="after")
    def _consistent(self) -> Scene:
        names = [m.name for m in self.mirrors]
        if (i := first_repeat(names)) is not None:
            raise ValueError(f"mirrors[{i}].name: duplicate mirror name {names[i]!r}")
        if self.illumination.beam_splitter and self.illumination.beam_splitter not in names:
            raise ValueError(
                f"illumination.beam_splitter: no mirror named {self.illumination.beam_splitter!r}"
            )
        ids = [m.id for m in self.markers]
        if (i := first_repeat(ids)) is not None:
            raise ValueError(f"markers[{i}].id: duplicate marker id {ids[i]}")
        known = set(names)
        for i, mk in enumerate(self.markers):
            for j, name in enumerate(mk.view):
                if name not in known:
                    raise ValueError(f"markers[{i}].view[{j}]: no mirror named {name!r}")
        sensors = [c.name for c in self.contact_sensors]
        if (i := first_repeat(sensors)) is not None:
            raise ValueError(f"contact_sensors[{i}].name: duplicate sensor name {sensors[i]!r}")
        for i, c in enumerate(self.contact_sensors):
            problem = sensor_rate_problem(c.rate_hz, self.camera.frame_rate_hz)
            if problem:
                raise ValueError(f"contact_sensors[{i}].rate_hz: {problem}")
        load = self.load
        if load is not None and load.kind == "tap" and load.tap_time_s >= load.duration_s:
            raise ValueError(
                f"load.tap_time_s: {load.tap_time_s:g} s is at or after the end of the "
                f"{load.duration_s:g} s record: the structure would never move"
            )
        self._check_in_front()
        return self

    def _check_in_front(self) -> None:
        # Plain geometry here (no twin.optics: the scene sits below every stage): the
        # marker's virtual image through its mirrors, p' = p − 2((p − c)·n̂)n̂ from the last
        # mirror back to the first, must lie beyond the focal length along the view axis.
        cam = np.asarray(self.camera.position_m, dtype=float)
        axis = np.asarray(self.camera.look_at_m, dtype=float) - cam
        axis /= np.linalg.norm(axis)
        for i, mk in enumerate(self.markers):
            p = np.asarray(mk.position_m, dtype=float)
            for name in reversed(mk.view):
                mirror = self.mirror(name)
                n = np.asarray(mirror.normal, dtype=float)
                n /= np.linalg.norm(n)
                p = p - 2.0 * float((p - np.asarray(mirror.center_m)) @ n) * n
            depth = float((p - cam) @ axis)
            if depth <= self.lens.focal_length_m:
                raise ValueError(
                    f"markers[{i}].attach_m: marker {mk.id} lies behind the camera "
                    f"(depth {depth:.3f} m along the optical axis)"
                )


def _type_name(ann: object) -> str:
    """Readable name of a field annotation (``3 × float``, ``'a' | 'b'``, ``Roi or none``)."""
    origin = getattr(ann, "__origin__", None)
    args = [a for a in getattr(ann, "__args__", ()) if a is not type(None)]
    if origin is Literal:
        return " | ".join(repr(a) for a in ann.__args__)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        names = {_type_name(a) for a in args}
        return f"{len(args)} × {names.pop()}" if len(names) == 1 else str(ann)
    if origin is Annotated or hasattr(ann, "__metadata__"):
        return _type_name(ann.__origin__)
    if args and len(getattr(ann, "__args__", ())) > len(args):  # Optional[X]
        return f"{' | '.join(_type_name(a) for a in args)} or none"
    return getattr(ann, "__name__", str(ann))


def models_in(ann: object) -> list[type[BaseModel]]:
    """The pydantic models inside a field annotation (``X``, ``tuple[X, ...]``, ``X | None``)."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    out: list[type[BaseModel]] = []
    for a in getattr(ann, "__args__", ()):
        out += models_in(a)
    return out


_BOUNDS = (("ge", "≥"), ("gt", ">"), ("le", "≤"), ("lt", "<"))


def _constraints(ann: object) -> list[object]:
    """Constraint objects inside an annotation (``Annotated`` metadata, in unions too)."""
    import typing

    out: list[object] = []
    if typing.get_origin(ann) is typing.Annotated:
        out += list(ann.__metadata__)
        ann = typing.get_args(ann)[0]
    for arg in typing.get_args(ann):
        out += _constraints(arg)
    return out


def range_text(info: object) -> str:
    """A field's allowed range as text (``≥ 0, ≤ 10``; empty when unbounded).

    Parameters
    ----------
    info : pydantic FieldInfo
        The field.

    Returns
    -------
    str
    """
    parts = []
    for c in [*info.metadata, *_constraints(info.annotation)]:
        for attr, sign in _BOUNDS:
            value = getattr(c, attr, None)
            if isinstance(value, int | float) and not isinstance(value, bool):
                parts.append(f"{sign} {value:g}")
    return ", ".join(dict.fromkeys(parts))


def field_reference(model: type[BaseModel] = Scene, prefix: str = "") -> list[dict[str, str]]:
    """Every field of the scene format: dotted path, type, default, allowed range and
    description."""
    rows: list[dict[str, str]] = []
    for name, info in model.model_fields.items():
        ann = info.annotation
        nested = models_in(ann)
        is_list = getattr(ann, "__origin__", None) is tuple and bool(nested)
        path = f"{prefix}{name}" + ("[]" if is_list else "")
        if info.is_required():
            default = "required"
        elif nested:
            default = "optional" if info.default is None else "defaults"
        else:
            default = repr(info.default)
        rows.append(
            {
                "field": path,
                "type": _type_name(ann),
                "default": default,
                "range": range_text(info),
                "description": info.description or "",
            }
        )
        for sub in nested:
            rows += field_reference(sub, path + ".")
    return rows
