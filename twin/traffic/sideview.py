"""The side-view counting camera (§4.3.3): frames of the deck with vehicles, the guardrail
in front of them, pedestrians and changing daylight, with known truth.

The camera looks across the span from beside the eastbound lane, so the image axis u
runs along the bridge (u = u_c − (z − z_c) / s_lane, s_lane the lane's scale in m/px:
the thesis's 36.55 mm/px for the near, eastbound (left-going) lane and 38.38 mm/px for
the far, westbound (right-going) one). Vehicles are drawn as side silhouettes — body,
darker windows, wheels at their axles — far lane first, then the near lane, the
pedestrians on the near sidewalk and the two-rail guardrail with posts every 2 m in
front of everything. Daylight drifts slowly and clouds pass; the sensor adds noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from twin.data.vehicles import VEHICLE_CLASSES
from twin.scene.models import Vehicle
from twin.traffic.generator import Pedestrian

#: Body heights (m) by class; trucks' cabs and boxes are taller than cars.
HEIGHT_M = {"kei_car": 1.65, "car": 1.45, "light_truck": 2.4}
TRUCK_HEIGHT_M = 3.2


@dataclass(frozen=True)
class LaneView:
    """How one lane appears: its travel direction, image scale and ground row."""

    name: str
    direction: int  # +1: along +z (eastbound, left-going in the image)
    m_per_px: float
    ground_row: int  # image row of the lane's road surface


@dataclass(frozen=True)
class SideView:
    """Geometry, timing and photometry of the counting camera (thesis defaults)."""

    width_px: int = 1920
    height_px: int = 1080
    frame_rate_hz: float = 60.0
    center_z_m: float = 51.5  # the field girder's mid-span (39 m + 12.5 m)
    center_u_px: float = 960.0
    lanes: tuple[LaneView, ...] = (
        LaneView("eastbound", 1, 36.55e-3, 760),
        LaneView("westbound", -1, 38.38e-3, 700),
    )
    roi_rows: tuple[int, int] = (560, 800)  # the deck band the counting reads (Fig. 4.7a)
    lines_u_px: tuple[float, float] = (760.0, 1160.0)  # the two detection lines
    rail_heights_m: tuple[float, ...] = (0.55, 0.95)  # guardrail rails above the sidewalk
    rail_thickness_m: float = 0.12
    post_spacing_m: float = 2.0
    post_width_m: float = 0.09
    daylight_drift: float = 0.10  # relative amplitude of the slow daylight change
    daylight_period_s: float = 420.0
    clouds_per_min: float = 0.5  # passing cloud shadows (−15 % for ~20 s)
    noise_dn: float = 2.0
    seed: int = 0
    near_sidewalk_row: int = 778

    def lane(self, direction: int) -> LaneView:
        return next(ln for ln in self.lanes if ln.direction == direction)

    def u_of_z(self, z_m: np.ndarray | float, lane: LaneView) -> np.ndarray:
        return self.center_u_px - (np.asarray(z_m, float) - self.center_z_m) / lane.m_per_px

    def z_of_u(self, u_px: float, lane: LaneView) -> float:
        return self.center_z_m - (u_px - self.center_u_px) * lane.m_per_px


def front_overhang_m(v: Vehicle) -> float:
    """Front bumper ahead of the front axle: half the length beyond the axle spread."""
    c = VEHICLE_CLASSES[v.vehicle_class]
    return (c.length_m - max(c.axle_offsets_m)) / 2


def vehicle_front_z(
    v: Vehicle, t_s: np.ndarray | float, span_start_z_m: float, span_end_z_m: float
) -> np.ndarray:
    """Front-bumper position along z at time t (the front axle reaches the span at entry)."""
    start = span_start_z_m if v.direction == 1 else span_end_z_m
    travel = v.speed_m_s * (np.asarray(t_s, float) - v.entry_time_s) + front_overhang_m(v)
    return start + v.direction * travel


def line_crossing_times(
    view: SideView, v: Vehicle, span: tuple[float, float]
) -> tuple[float, float]:
    """True times at which the vehicle's front crosses the first and second detection line
    it meets (in its direction of travel)."""
    lane = view.lane(v.direction)
    us = sorted(view.lines_u_px, reverse=v.direction == 1)  # left-going: right line first
    out = []
    for u in us:
        z = view.z_of_u(u, lane)
        start = span[0] if v.direction == 1 else span[1]
        out.append(v.entry_time_s + (v.direction * (z - start) - front_overhang_m(v)) / v.speed_m_s)
    return out[0], out[1]


@dataclass
class SideViewRenderer:
    """Draws counting-camera frames of a traffic stream."""

    view: SideView
    vehicles: list[Vehicle]
    pedestrians: list[Pedestrian] = field(default_factory=list)
    span: tuple[float, float] = (39.0, 64.0)

    def __post_init__(self) -> None:
        v = self.view
        rng = np.random.default_rng(v.seed)
        self._background = self._scene_background(rng)
        self._noise = rng.normal(0, v.noise_dn, (8, v.height_px, v.width_px)).astype(np.float32)
        self._occluder = self._guardrail()
        ln = [(veh, VEHICLE_CLASSES[veh.vehicle_class]) for veh in self.vehicles]
        self._looks = [
            (
                float(rng.choice([rng.uniform(25, 70), rng.uniform(160, 235)])),
                HEIGHT_M.get(c.name, TRUCK_HEIGHT_M),
            )
            for _, c in ln
        ]
        self._windows = self._visible_windows()
        n_clouds = rng.poisson(v.clouds_per_min * self._duration() / 60)
        self._clouds = rng.uniform(0, self._duration(), n_clouds)

    def _duration(self) -> float:
        ends = [veh.entry_time_s + 120 for veh in self.vehicles] or [60.0]
        return max(ends)

    def _scene_background(self, rng: np.random.Generator) -> np.ndarray:
        v = self.view
        h, w = v.height_px, v.width_px
        img = np.empty((h, w), np.float32)
        rows = np.arange(h)[:, None]
        img[:] = np.where(rows < 520, 190 - 0.05 * rows, 115.0)  # sky, then far bank / road
        far, near = v.lane(-1).ground_row, v.lane(1).ground_row
        img[far - 4 : far + 2] = 95  # lane marking shadow line
        img[near + 6 : near + 40] = 85  # deck edge and girder web
        img[near + 40 :] = 60
        tex = rng.normal(0, 6, (h // 8 + 1, w // 8 + 1)).astype(np.float32)
        import cv2

        img += cv2.resize(tex, (w, h), interpolation=cv2.INTER_LINEAR)[:h, :w]
        return img

    def _guardrail(self) -> list[tuple[int, int, int, int]]:
        """Rectangles (row0, row1, col0, col1) of the near guardrail: rails and posts."""
        v = self.view
        lane = v.lane(1)
        s = lane.m_per_px
        ground = v.near_sidewalk_row
        rects = []
        for hgt in v.rail_heights_m:
            rects.append(
                (
                    round(ground - (hgt + v.rail_thickness_m) / s),
                    round(ground - hgt / s),
                    0,
                    v.width_px,
                )
            )
        z_left, z_right = v.z_of_u(0, lane), v.z_of_u(v.width_px, lane)
        top = round(ground - (max(v.rail_heights_m) + v.rail_thickness_m) / s)
        for z in np.arange(np.floor(z_right), np.ceil(z_left), v.post_spacing_m):
            u = float(v.u_of_z(z, lane))
            a, b = round(u), round(u + v.post_width_m / s)
            if b > 0 and a < v.width_px:
                rects.append((top, ground, max(a, 0), max(b, a + 1)))
        return rects

    def gain(self, t_s: float) -> float:
        """Daylight level at time t (relative)."""
        v = self.view
        g = 1 + v.daylight_drift * np.sin(2 * np.pi * t_s / v.daylight_period_s)
        for c in self._clouds:
            if c <= t_s < c + 20:
                g *= 1 - 0.15 * np.sin(np.pi * (t_s - c) / 20)
        return float(g)

    def _ends_u(self, i: int, t_s: float) -> np.ndarray:
        veh = self.vehicles[i]
        front = vehicle_front_z(veh, t_s, *self.span)
        rear = front - veh.direction * VEHICLE_CLASSES[veh.vehicle_class].length_m
        return self.view.u_of_z(np.array([front, rear]), self.view.lane(veh.direction))

    def _visible_windows(self) -> np.ndarray:
        """(N, 2) times between which each vehicle can be in the frame: its image moves
        linearly, so the front edge must lie in [−max(0, c), W − min(0, c)) with c the
        rear's offset from the front (px); widened by a frame either side."""
        w = self.view.width_px
        out = np.empty((len(self.vehicles), 2))
        pad = 1.0 / self.view.frame_rate_hz
        for i in range(len(self.vehicles)):
            (f0, r0), (f1, _) = self._ends_u(i, 0.0), self._ends_u(i, 1.0)
            rate, c = f1 - f0, r0 - f0  # px/s of the front, rear − front
            ends = (np.array([-max(0.0, c), w - min(0.0, c)]) - f0) / rate
            out[i] = ends.min() - pad, ends.max() + pad
        return out

    def visible(self, t_s: float) -> list[int]:
        """Indices of the vehicles with some part in the frame at time t."""
        near = np.flatnonzero((self._windows[:, 0] <= t_s) & (t_s <= self._windows[:, 1]))
        out = []
        for i in near:  # the exact test, on the few whose window holds t
            us = self._ends_u(int(i), t_s)
            if us.max() >= 0 and us.min() < self.view.width_px:
                out.append(int(i))
        return out

    def _draw_vehicle(self, img: np.ndarray, i: int, t_s: float) -> None:
        veh = self.vehicles[i]
        cls = VEHICLE_CLASSES[veh.vehicle_class]
        lane = self.view.lane(veh.direction)
        s = lane.m_per_px
        front = vehicle_front_z(veh, t_s, *self.span)
        rear = front - veh.direction * cls.length_m
        u0, u1 = sorted(float(x) for x in self.view.u_of_z(np.array([front, rear]), lane))
        lum, height = self._looks[i]
        g = lane.ground_row
        top = round(g - height / s)
        clear = round(g - 0.3 / s)
        a, b = max(round(u0), 0), min(round(u1), self.view.width_px)
        if b <= a:
            return
        img[top:clear, a:b] = lum
        # windows: the upper third, darker (or lighter on a dark body)
        wl = lum * 0.45 if lum > 120 else lum + 60
        wt = top + max(2, (clear - top) // 8)
        img[wt : wt + (clear - top) // 3, a + (b - a) // 10 : b - (b - a) // 10] = wl
        r = max(2, round(0.35 / s))
        axle_z = front - veh.direction * (front_overhang_m(veh) + np.asarray(cls.axle_offsets_m))
        for uz in self.view.u_of_z(axle_z, lane):
            c = round(float(uz))
            lo, hi = max(c - r, 0), min(c + r, self.view.width_px)
            if hi > lo:
                img[g - 2 * r : g, lo:hi] = 25

    def _draw_pedestrian(self, img: np.ndarray, p: Pedestrian, t_s: float) -> None:
        lane = self.view.lane(1)
        s = lane.m_per_px
        z0 = self.view.z_of_u(self.view.width_px if p.direction == 1 else 0, lane)
        z = z0 + p.direction * p.speed_m_s * (t_s - p.entry_time_s)
        u = float(self.view.u_of_z(z, lane))
        if not -20 < u < self.view.width_px + 20:
            return
        g = self.view.near_sidewalk_row
        a, b = max(round(u - 0.25 / s), 0), min(round(u + 0.25 / s), self.view.width_px)
        if b > a:
            img[round(g - 1.7 / s) : g, a:b] = 45

    def radiance(self, t_s: float, rows: tuple[int, int] | None = None) -> np.ndarray:
        """Noise-free frame at time t (DN before the daylight gain), float32. With
        ``rows`` only that band is valid (the buffer is reused between calls)."""
        r0, r1 = rows or (0, self.view.height_px)
        if not hasattr(self, "_canvas"):
            self._canvas = np.empty_like(self._background)
        img = self._canvas
        img[r0:r1] = self._background[r0:r1]  # drawing below clips to the frame
        order = sorted(self.visible(t_s), key=lambda i: self.vehicles[i].direction)  # far first
        for i in order:
            self._draw_vehicle(img, i, t_s)
        for p in self.pedestrians:
            self._draw_pedestrian(img, p, t_s)
        for q0, q1, c0, c1 in self._occluder:  # the galvanised guardrail, in front
            img[q0:q1, c0:c1] = 140
        return img

    def frame(self, k: int, rows: tuple[int, int] | None = None) -> np.ndarray:
        """Frame k (time k / fps) as the camera reads it out: 8-bit grey. ``rows``
        renders only that band of rows (the counting ROI); the rest is black."""
        t = k / self.view.frame_rate_hz
        r0, r1 = rows or (0, self.view.height_px)
        band = self.radiance(t, rows)[r0:r1]
        band *= np.float32(self.gain(t))
        band += self._noise[k % len(self._noise), r0:r1]
        np.clip(band, 0, 255, out=band)
        out = np.zeros((self.view.height_px, self.view.width_px), np.uint8)
        out[r0:r1] = band
        return out
