"""Vehicle counting from the side-view camera, as §4.3.3 describes.

Per frame: the deck ROI minus a background (the temporal median of the first seconds,
refreshed at intervals when the road is empty, scaled to the frame's daylight level),
thresholded; blobs closer than ``merge_px`` (10 px) are merged, so the guardrail's rails
and posts do not cut a vehicle apart. Each lane is read in its own band of rows: the
near (eastbound, left-going) lane below the far lane's road line, where no far vehicle
reaches; the far (westbound, right-going) lane above it, where only tall near vehicles
intrude — far blobs under such a vehicle are treated as occluded. A blob at least
``min_width_px`` (60 px) wide opens a track; tracks follow the vehicle's front edge,
coast through occlusion, and must move in their lane's direction (the thesis's ID
selection by movement direction). Crossing the two detection lines gives the speed
(line spacing over the time between crossings) and the count; the length is the blob
width while the vehicle is seen whole, times the lane's scale (36.55 / 38.38 mm/px).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from twin.errors import TwinError


class _Config(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class LaneBand(_Config):
    """A lane as the counter reads it."""

    name: str
    direction: Literal[1, -1] = Field(
        description="+1: vehicles move left in the image (eastbound), −1: right."
    )
    m_per_px: float = Field(gt=0, description="Lane scale along the road (m per pixel).")
    rows: tuple[int, int] = Field(description="Band of frame rows searched for this lane.")


class CountingConfig(_Config):
    """Parameters of the counting pipeline (thesis values by default), validated like a
    scene: unknown keys, wrong types and out-of-range values are refused."""

    lanes: tuple[LaneBand, ...] = Field(min_length=1)
    lines_u_px: tuple[float, float] = Field(description="The two detection lines (columns).")
    frame_rate_hz: float = Field(default=60.0, gt=0)
    threshold_dn: float = Field(default=28.0, ge=0, description="Foreground threshold.")
    merge_px: int = Field(default=10, ge=0, description="Blobs closer than this are merged.")
    min_width_px: int = Field(default=60, ge=1, description="Narrowest blob that is a vehicle.")
    min_blob_px: int = Field(default=40, ge=1, description="Narrower blobs are ignored.")
    background_init_s: float = Field(default=4.0, gt=0)
    background_refresh_s: float = Field(default=600.0, gt=0)
    coast_s: float = Field(default=2.0, ge=0, description="A lost track coasts this long.")
    expected_speed_m_s: float = Field(default=12.5, gt=0, description="A new track's speed.")
    occlusion_margin_px: int = Field(
        default=5, ge=0, description="Far-lane blobs within this of a near vehicle are hidden."
    )
    gate_min_px: float = Field(
        default=30.0, gt=0, description="Smallest gate around a track's predicted front."
    )
    gate_frames: float = Field(
        default=4.0, gt=0, description="The gate also spans this many frames of motion."
    )
    fragment_px: float = Field(
        default=200.0, ge=0, description="A new blob this near a track is a fragment of it."
    )
    velocity_memory: float = Field(
        default=0.7, ge=0, lt=1, description="Weight of the old velocity in each update."
    )

    @classmethod
    def from_view(cls, view: object) -> CountingConfig:
        """The configuration matching a :class:`twin.traffic.sideview.SideView`."""
        near, far = view.lane(1), view.lane(-1)
        r0, r1 = view.roi_rows
        return cls(
            lanes=(
                LaneBand(
                    name=near.name,
                    direction=1,
                    m_per_px=float(near.m_per_px),
                    rows=(int(far.ground_row + 6), int(r1)),
                ),
                LaneBand(
                    name=far.name,
                    direction=-1,
                    m_per_px=float(far.m_per_px),
                    rows=(int(r0), int(far.ground_row + 3)),
                ),
            ),
            lines_u_px=tuple(float(u) for u in view.lines_u_px),
            frame_rate_hz=float(view.frame_rate_hz),
        )

    def to_dict(self) -> dict:
        """Every field, JSON-ready (the inverse of :meth:`from_dict`)."""
        return self.model_dump(mode="json")

    @classmethod
    def from_dict(cls, d: dict, *, source: str = "<config>") -> CountingConfig:
        """Validate a mapping (e.g. a JSON file); a bad one raises a one-line TwinError
        naming ``source``, the field and the reason."""
        try:
            return cls.model_validate_json(json.dumps(d))  # JSON arrays → tuples, no coercion
        except ValidationError as exc:
            err = exc.errors(include_url=False)[0]
            where = ".".join(str(p) for p in err["loc"])
            msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"]
            raise TwinError(f"{source}: {where}: {msg}") from None


@dataclass
class _Track:
    id: int
    lane: LaneBand
    front_px: float
    vel_px: float  # px per frame, signed (negative: moving left)
    last_k: int
    first_k: int
    widths: list[float] = field(default_factory=list)
    crossings: dict[int, float] = field(default_factory=dict)
    moved_px: float = 0.0
    counted: bool = False


@dataclass(frozen=True)
class CountedVehicle:
    """One counted vehicle."""

    id: int
    direction: str  # lane name: "eastbound" / "westbound"
    going: str  # "left" / "right" in the image
    time_s: float  # crossing of the second detection line
    first_line_s: float
    speed_m_s: float
    length_m: float
    width_px: float


def _blobs(mask: np.ndarray, min_area: int) -> list[tuple[int, int, int, int]]:
    """(x0, x1, top, bottom) of each connected blob of ``mask`` (band coordinates)."""
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    out = []
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        if area >= min_area:
            out.append((int(x), int(x + w), int(y), int(y + h)))
    return out


class VehicleCounter:
    """Streaming counter: feed frames with :meth:`update`, read :attr:`vehicles`."""

    def __init__(self, config: CountingConfig, width_px: int) -> None:
        self.cfg = config
        self.width = width_px
        self.rows = (min(ln.rows[0] for ln in config.lanes), max(ln.rows[1] for ln in config.lanes))
        self.background: np.ndarray | None = None
        self._bg_ref = 1.0
        self._last_refresh_k = 0
        self._next_id = 1
        self.tracks: list[_Track] = []
        self.vehicles: list[CountedVehicle] = []
        m = config.merge_px + 1
        self._k_close = cv2.getStructuringElement(cv2.MORPH_RECT, (m, m))
        self._k_open = cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3))

    # -- background ------------------------------------------------------------------
    def set_background(self, roi: np.ndarray, k: int) -> None:
        self.background = roi.astype(np.float32)
        self._bg_ref = float(np.median(self.background[::8, ::8]))
        self._last_refresh_k = k

    def _foreground(self, roi: np.ndarray) -> np.ndarray:
        g = float(np.median(roi[::8, ::8])) / max(self._bg_ref, 1e-6)
        diff = cv2.absdiff(roi.astype(np.float32), self.background * np.float32(g))
        mask = (diff > self.cfg.threshold_dn).astype(np.uint8)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self._k_open)
        return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self._k_close)

    # -- tracking --------------------------------------------------------------------
    def update(self, k: int, frame: np.ndarray) -> None:
        """Process frame k (grey or BGR, full frame)."""
        if frame.ndim == 3:
            frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        roi = frame[self.rows[0] : self.rows[1]]
        if self.background is None:
            self.set_background(roi, k)
        mask = self._foreground(roi)
        near = [ln for ln in self.cfg.lanes if ln.direction == 1]
        found: dict[str, list] = {}
        for ln in sorted(self.cfg.lanes, key=lambda x: -x.direction):  # near lane first
            band = mask[ln.rows[0] - self.rows[0] : ln.rows[1] - self.rows[0]]
            found[ln.name] = _blobs(band, self.cfg.min_blob_px)
        # far-band blobs under a tall near-lane vehicle: occluded, not evidence
        near_tracks = [t for t in self.tracks if t.lane.direction == 1]
        quiet = True
        for ln in self.cfg.lanes:
            blobs = found[ln.name]
            if ln.direction == -1 and near:
                spans = [(x0, x1) for x0, x1, _, _ in found[near[0].name]]
                spans += [self._extent(t) for t in near_tracks]
                m = self.cfg.occlusion_margin_px
                blobs = [
                    b for b in blobs if not any(b[0] < s1 + m and b[1] > s0 - m for s0, s1 in spans)
                ]
            quiet &= not any(b[1] - b[0] >= self.cfg.min_width_px for b in blobs)
            self._associate(ln, blobs, k)
        self._retire(k)
        if (
            quiet
            and not self.tracks
            and k - self._last_refresh_k >= self.cfg.background_refresh_s * self.cfg.frame_rate_hz
        ):
            self.set_background(roi, k)

    def _extent(self, t: _Track) -> tuple[float, float]:
        w = np.median(t.widths) if t.widths else self.cfg.min_width_px
        return (
            (t.front_px, t.front_px + w) if t.lane.direction == 1 else (t.front_px - w, t.front_px)
        )

    def _associate(self, lane: LaneBand, blobs: list, k: int) -> None:
        cfg = self.cfg
        mine = [t for t in self.tracks if t.lane is lane]
        used = set()
        pairs = []
        for ti, t in enumerate(mine):
            pred = t.front_px + t.vel_px * (k - t.last_k)
            gate = max(cfg.gate_min_px, cfg.gate_frames * abs(t.vel_px))
            for bi, (x0, x1, _, _) in enumerate(blobs):
                front = x0 if lane.direction == 1 else x1
                if abs(front - pred) < gate:
                    pairs.append((abs(front - pred), ti, bi))
        done_t = set()
        for _, ti, bi in sorted(pairs):
            if ti in done_t or bi in used:
                continue
            done_t.add(ti)
            used.add(bi)
            self._observe(mine[ti], blobs[bi], k)
        default_v = -lane.direction * cfg.expected_speed_m_s / (lane.m_per_px * cfg.frame_rate_hz)
        for bi, (x0, x1, _, _) in enumerate(blobs):
            if bi in used or x1 - x0 < cfg.min_width_px:
                continue
            front = x0 if lane.direction == 1 else x1
            at_edge = x1 >= self.width - 2 if lane.direction == 1 else x0 <= 1
            if not at_edge and any(
                abs((t.front_px + t.vel_px * (k - t.last_k)) - front) < cfg.fragment_px
                for t in mine
            ):
                continue  # a fragment of a vehicle already tracked
            t = _Track(self._next_id, lane, float(front), default_v, k, k)
            self._next_id += 1
            self.tracks.append(t)
            self._observe(t, blobs[bi], k, first=True)

    def _observe(self, t: _Track, blob: tuple, k: int, first: bool = False) -> None:
        x0, x1, _, _ = blob
        front = float(x0 if t.lane.direction == 1 else x1)
        if not first:
            dk = max(k - t.last_k, 1)
            v = (front - t.front_px) / dk
            w = self.cfg.velocity_memory
            t.vel_px = w * t.vel_px + (1 - w) * v
            self._cross(t, t.front_px, front, t.last_k, k)
            t.moved_px += front - t.front_px
        t.front_px, t.last_k = front, k
        whole = x0 > 2 and x1 < self.width - 2
        if whole:
            t.widths.append(float(x1 - x0))

    def _cross(self, t: _Track, u_a: float, u_b: float, k_a: int, k_b: int) -> None:
        fps = self.cfg.frame_rate_hz
        for i, line in enumerate(self.cfg.lines_u_px):
            if i not in t.crossings and (u_a - line) * (u_b - line) <= 0 and u_a != u_b:
                f = (line - u_a) / (u_b - u_a)
                t.crossings[i] = (k_a + f * (k_b - k_a)) / fps
        if len(t.crossings) == 2 and not t.counted:
            self._count(t)

    def _count(self, t: _Track) -> None:
        t.counted = True
        going_left = t.moved_px < 0
        if going_left != (t.lane.direction == 1):
            return  # moving against its lane: not a vehicle of this lane (thesis ID check)
        (t0, t1) = sorted(t.crossings.values())
        spacing_m = abs(self.cfg.lines_u_px[1] - self.cfg.lines_u_px[0]) * t.lane.m_per_px
        width = float(np.median(t.widths)) if t.widths else float("nan")
        self.vehicles.append(
            CountedVehicle(
                id=t.id,
                direction=t.lane.name,
                going="left" if going_left else "right",
                time_s=t1,
                first_line_s=t0,
                speed_m_s=spacing_m / max(t1 - t0, 1e-9),
                length_m=width * t.lane.m_per_px,
                width_px=width,
            )
        )

    def _retire(self, k: int) -> None:
        limit = self.cfg.coast_s * self.cfg.frame_rate_hz
        keep = []
        for t in self.tracks:
            if k - t.last_k <= limit:
                # a coasting track still crosses lines on its prediction
                if k > t.last_k and len(t.crossings) < 2:
                    pred = t.front_px + t.vel_px * (k - t.last_k)
                    prev = t.front_px + t.vel_px * (k - 1 - t.last_k)
                    self._cross(t, prev, pred, k - 1, k)
                keep.append(t)
        self.tracks = keep


def count_vehicles(
    frames: Iterable[tuple[int, np.ndarray]],
    config: CountingConfig,
    *,
    progress: Callable[[int], None] | None = None,
) -> list[CountedVehicle]:
    """Count the vehicles in a frame sequence (§4.3.3).

    The background starts as the per-pixel median of frames sampled over the first
    ``background_init_s`` seconds (the frames are kept and then counted), so a vehicle
    present at the start does not stay in it.

    Parameters
    ----------
    frames : iterable of (int, ndarray)
        Frame index and frame (grey or BGR).
    config : CountingConfig
        Lanes, detection lines, thresholds.
    progress : callable, optional
        Called with the number of frames counted so far.

    Returns
    -------
    list of CountedVehicle
        Per vehicle: id, direction, crossing time, speed and length.
    """
    it = iter(frames)
    head = []
    n_init = max(1, int(config.background_init_s * config.frame_rate_hz))
    for item in it:
        head.append(item)
        if len(head) >= n_init:
            break
    if not head:
        return []
    width = head[0][1].shape[1]
    counter = VehicleCounter(config, width)

    def grey(f: np.ndarray) -> np.ndarray:
        return cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) if f.ndim == 3 else f

    r0, r1 = counter.rows
    samples = [grey(f)[r0:r1] for _, f in head[:: max(1, len(head) // 24)]]
    counter.set_background(np.median(np.stack(samples), axis=0), head[0][0])
    done = 0
    for k, f in head:
        counter.update(k, f)
        done += 1
        if progress:
            progress(done)
    for k, f in it:
        counter.update(k, f)
        done += 1
        if progress:
            progress(done)
    return counter.vehicles
