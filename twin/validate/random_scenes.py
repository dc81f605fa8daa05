"""Scenes drawn at random, for checking a model on set-ups it was never fitted to.

:func:`random_scene` builds a complete scene from a seed: a Warren truss in a laboratory
(5–15 m away) or a plate-girder span outdoors (15–60 m), a camera on the abutment looking
along it, 3–7 markers on the near chord or girder edge — corner cubes under coaxial light,
LEDs, or printed speckle targets in daylight (one of them a fiducial on the abutment) —
a lens whose focal length gives the markers 12–70 px images, a random stop focused at the
balanced distance, random light level, exposure, read noise and full well, heat haze on
or off, and a tap or (on a girder) a truck. Whether the set-up can be measured at all is
not decided here: a caller asks the planner and draws again.
"""

from __future__ import annotations

import numpy as np

from twin.scene.models import Scene

F_STOPS = (4.0, 5.6, 8.0, 11.0, 16.0, 22.0, 32.0)


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _structure(rng: np.random.Generator) -> tuple[dict, dict]:
    """The structure table and what the rest needs of it (edge x, y, z range, distance)."""
    if rng.random() < 0.5:
        length, width = float(rng.uniform(3.0, 6.0)), float(rng.uniform(0.3, 0.6))
        z0 = float(rng.uniform(5.0, 15.0 - length))
        panels = int(rng.choice([6, 8, 10]))
        s = {
            "kind": "warren_truss",
            "length_m": length,
            "width_m": width,
            "height_m": float(rng.uniform(0.2, 0.4)),
            "origin_m": [float(rng.uniform(0.1, 0.3)), 0.3, z0],
            "panels": panels,
            "deck_plates": 8 if panels == 8 else 0,
            "material": str(rng.choice(["aluminium", "steel"])),
            "damping_ratio": float(rng.uniform(0.005, 0.03)),
        }
        edge = {"x": s["origin_m"][0] - width / 2, "y": 0.3, "z0": z0, "length": length}
        return s, edge | {"field": False}
    girders = int(rng.integers(2, 5))
    length = float(rng.uniform(15.0, 35.0))
    z0 = float(rng.uniform(15.0, 60.0 - length))
    width = 3.0 * (girders - 1) + 3.4
    s = {
        "kind": "plate_girder",
        "length_m": length,
        "width_m": width,
        "height_m": float(rng.uniform(0.9, 1.8)),
        "origin_m": [float(rng.uniform(1.5, 4.0)) + width / 2 - 1.7, 0.0, z0],
        "material": "composite",
        "girders": girders,
        "girder_spacing_m": 3.0,
        "damping_ratio": float(rng.uniform(0.01, 0.03)),
    }
    edge = {"x": s["origin_m"][0] - width / 2, "y": 0.0, "z0": z0, "length": length}
    return s, edge | {"field": True}


def _markers(rng: np.random.Generator, edge: dict, kind: str) -> list[dict]:
    n = int(rng.integers(3, 8))
    zs = edge["z0"] + edge["length"] * (np.arange(1, n + 1) / (n + 1))
    lo, hi = {"corner_cube": (0.008, 0.025), "led": (0.005, 0.02), "printed": (0.04, 0.15)}[kind]
    if edge["field"] and kind != "printed":
        lo, hi = 2 * lo, 3 * hi
    size = _log_uniform(rng, lo, hi)
    out = [
        {
            "id": i + 1,
            "kind": kind,
            "diameter_m": size,
            "attach_m": [edge["x"], edge["y"] + 0.2 * (i % 2), float(z)],
            "side": "right",
        }
        for i, z in enumerate(zs)
    ]
    if kind == "printed":  # a fiducial on the far abutment: Eq. (4.1)
        z_end = edge["z0"] + edge["length"]
        out.insert(
            0,
            {
                "id": 0,
                "kind": kind,
                "diameter_m": size,
                "attach_m": [edge["x"], edge["y"] - 0.4, z_end + 0.4],
                "side": "right",
                "fiducial": True,
                "node": "abutment_east" if edge["field"] else None,
            },
        )
        if out[0]["node"] is None:
            out.pop(0)
    return out


def _light(rng: np.random.Generator, kind: str, f_number: float, exposure_s: float, sensor: dict):
    """Illumination (and mirrors) that put the in-focus level at 15–90 % of full scale."""
    level = float(rng.uniform(0.15, 0.9))
    e_full = sensor["full_well_e"]
    radiance = level * e_full / (sensor["electrons_per_radiance_s"] / f_number**2 * exposure_s)
    if kind == "corner_cube":
        radiance /= 0.25 * 0.998  # the 50/50 splitter twice, the cube's plateau
        mirror = {
            "name": "splitter",
            "kind": "beam_splitter",
            "center_m": [0.0, 0.0, 0.1],
            "normal": [0.707107, 0.0, -0.707107],
            "size_m": [0.1, 0.1],
            "reflectance": 0.5,
            "transmittance": 0.5,
        }
        return {"kind": "coaxial", "beam_splitter": "splitter", "radiance": radiance}, [mirror]
    if kind == "led":
        return {"kind": "self_luminous", "radiance": radiance}, []
    light = {"kind": "daylight", "radiance": radiance / 0.9, "background_radiance": 0.2 * radiance}
    return light, []


def random_scene(seed: int) -> Scene:
    """A complete random scene (see the module's description) from ``seed``."""
    rng = np.random.default_rng(seed)
    structure, edge = _structure(rng)
    kind = str(rng.choice(["corner_cube", "led", "printed"]))
    markers = _markers(rng, edge, kind)
    cam_y = edge["y"] + float(rng.uniform(0.2, 1.5))
    cam_x = edge["x"] + float(rng.uniform(-0.4, 0.4)) if not edge["field"] else edge["x"] + 1.5
    cam = [cam_x, cam_y, 0.0]
    zs = [m["attach_m"][2] for m in markers]
    d_min, d_max = min(zs), max(zs)
    mid = [float(np.mean([m["attach_m"][i] for m in markers])) for i in range(3)]
    pitch = float(rng.choice([3.45e-6, 5.5e-6, 6.5e-6]))
    px = float(rng.uniform(12.0, 70.0))
    focal = px * pitch * float(np.mean(zs)) / markers[-1]["diameter_m"]
    # no longer than keeps every marker within 80 % of the sensor's half-height of the axis
    rays = np.array([m["attach_m"] for m in markers]) - np.array(cam)
    rays /= np.linalg.norm(rays, axis=1)[:, None]
    axis = np.array(mid) - np.array(cam)
    axis /= np.linalg.norm(axis)
    widest = float(np.max(np.arccos(np.clip(rays @ axis, -1.0, 1.0))))
    focal = min(focal, 0.8 * 768 * pitch / max(np.tan(widest), 1e-6))
    sensor = {
        "resolution_px": [2048, 1536],
        "pixel_pitch_m": pitch,
        "bit_depth": 8,
        "full_well_e": _log_uniform(rng, 6000.0, 30000.0),
        "read_noise_e": _log_uniform(rng, 3.0, 25.0),
        "electrons_per_radiance_s": 1.239e10,
    }
    f_number = float(rng.choice(F_STOPS))
    exposure = _log_uniform(rng, 5e-4, 4e-3)
    light, mirrors = _light(rng, kind, f_number, exposure, sensor)
    if mirrors:
        mirrors[0]["center_m"] = [cam[0], cam[1], 0.1]
    field = edge["field"]
    frame_rate = (
        float(rng.choice([60.0, 100.0, 120.0])) if field else float(rng.choice([120.0, 240.0]))
    )
    exposure = min(exposure, 0.8 / frame_rate)
    load = _load(rng, structure, edge)
    data = {
        "name": f"random scene {seed}",
        "description": "drawn by twin.validate.random_scenes",
        "camera": {
            "position_m": cam,
            "look_at_m": mid,
            "frame_rate_hz": frame_rate,
            "exposure_s": exposure,
        },
        "lens": {
            "focal_length_m": focal,
            "f_number": f_number,
            "focus_distance_m": 2 * d_min * d_max / (d_min + d_max),
            "permissible_blur_px": 40.0,
        },
        "sensor": sensor,
        "illumination": light,
        "mirrors": mirrors,
        "structure": structure,
        "markers": [{k: v for k, v in m.items() if v is not None} for m in markers],
        "load": load,
    }
    if rng.random() < 0.5:
        cn2 = _log_uniform(rng, 1e-16, 2e-15) if field else _log_uniform(rng, 1e-15, 1e-13)
        data["atmosphere"] = {"cn2_m23": cn2, "outer_scale_m": 2.0 if field else 0.5}
    return Scene.model_validate(data)


def _load(rng: np.random.Generator, structure: dict, edge: dict) -> dict:
    """A truck on a girder half the time, else a tap at mid-span (force by the structure)."""
    if edge["field"] and rng.random() < 0.5:
        speed = float(rng.uniform(8.0, 20.0))
        return {
            "kind": "traffic",
            "duration_s": round((edge["length"] + 14.0) / speed + 0.6, 2),
            "vehicles": [
                {
                    "vehicle_class": "three_axle_truck",
                    "speed_m_s": speed,
                    "lane_x_m": 2.3,
                    "entry_time_s": 0.3,
                    "direction": int(rng.choice([1, -1])),
                }
            ],
        }
    force = _log_uniform(rng, 2e3, 5e4) if edge["field"] else _log_uniform(rng, 30.0, 300.0)
    return {
        "kind": "tap",
        "duration_s": 1.5 if edge["field"] else 1.0,
        "tap_time_s": 0.5,
        "tap_force_n": force,
        "tap_nodes": [_tap_node(structure)],
    }


def _tap_node(structure: dict) -> str:
    """The mid-span node of the near chord or girder."""
    if structure["kind"] == "warren_truss":
        return f"lower_right_{structure['panels'] // 2}"
    return "girder_0_10"
