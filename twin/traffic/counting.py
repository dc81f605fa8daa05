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

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field

import cv2
import numpy as np


@dataclass(frozen=True)
class LaneBand:
    """A lane as the counter reads it."""

    name: str
    direction: int  # +1: vehicles move left in the image (eastbound), −1: right
    m_per_px: float
    rows: tuple[int, int]  # band of frame rows searched for this lane's vehicles


@dataclass(frozen=True)
class CountingConfig:
    """Parameters of the counting pipeline (thesis values by default)."""

    lanes: tuple[LaneBand, ...]
    lines_u_px: tuple[float, float]
    frame_rate_hz: float = 60.0
    threshold_dn: float = 28.0
    merge_px: int = 10
    min_width_px: int = 60
    background_init_s: float = 4.0
    background_refresh_s: float = 600.0
    coast_s: float = 2.0
    expected_speed_m_s: float = 12.5

    @classmethod
    def from_view(cls, view) -> CountingConfig:
        """The configuration matching a :class:`twin.traffic.sideview.SideView`."""
        near, far = view.lane(1), view.lane(-1)
        r0, r1 = view.roi_rows
        return cls(
            lanes=(
                LaneBand(near.name, 1, near.m_per_px, (far.ground_row + 6, r1)),
                LaneBand(far.name, -1, far.m_per_px, (r0, far.ground_row + 3)),
            ),
            lines_u_px=view.lines_u_px,
            frame_rate_hz=view.frame_rate_hz,
        )

    def to_dict(self) -> dict:
        """Every field, JSON-ready (the inverse of :meth:`from_dict`)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> CountingConfig:
        lanes = tuple(
            LaneBand(ln["name"], int(ln["direction"]), float(ln["m_per_px"]), tuple(ln["rows"]))
            for ln in d["lanes"]
        )
        rest = {k: v for k, v in d.items() if k not in ("lanes", "lines_u_px")}
        return cls(lanes=lanes, lines_u_px=tuple(d["lines_u_px"]), **rest)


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
            found[ln.name] = _blobs(band, 40)
        # far-band blobs under a tall near-lane vehicle: occluded, not evidence
        near_tracks = [t for t in self.tracks if t.lane.direction == 1]
        quiet = True
        for ln in self.cfg.lanes:
            blobs = found[ln.name]
            if ln.direction == -1 and near:
                spans = [(x0, x1) for x0, x1, _, _ in found[near[0].name]]
                spans += [self._extent(t) for t in near_tracks]
                blobs = [
                    b for b in blobs if not any(b[0] < s1 + 5 and b[1] > s0 - 5 for s0, s1 in spans)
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
            gate = max(30.0, 4 * abs(t.vel_px))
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
                abs((t.front_px + t.vel_px * (k - t.last_k)) - front) < 200 for t in mine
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
            t.vel_px = 0.7 * t.vel_px + 0.3 * v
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
    """Count the vehicles in a frame sequence.

    The background starts as the per-pixel median of frames sampled over the first
    ``background_init_s`` seconds (the frames are kept and then counted), so a vehicle
    present at the start does not stay in it.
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
