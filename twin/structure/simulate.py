"""Run a scene's load case through its structure: the ground truth that drives the frames."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from twin.backend import require_memory
from twin.data.vehicles import VEHICLE_CLASSES
from twin.errors import TwinError
from twin.scene.models import Scene, sensor_rate_problem
from twin.structure.build import build_model, scene_modes
from twin.structure.kinematics import marker_shapes
from twin.structure.loads import (
    ambient_modal_force,
    half_sine_pulse,
    longitudinal_lines,
    moving_load_modal_force,
    nodal_modal_force,
)
from twin.structure.model import FEModel
from twin.structure.modes import ModalBasis
from twin.structure.response import modal_response
from twin.structure.truth import GroundTruth
from twin.structure.vehicles import axle_positions

#: Keep full node displacements in the ground truth only below this many values.
NODE_HISTORY_LIMIT = 20_000_000


def internal_oversampling(scene: Scene) -> int:
    """Solver steps per frame: enough to resolve a tap pulse (≥ 8 steps per pulse) and a
    whole number of steps per sample of every contact sensor."""
    load = scene.load
    fps = scene.camera.frame_rate_hz
    over = 1
    if load is not None and load.kind == "tap":
        over = max(1, math.ceil(1.0 / fps / (load.tap_duration_s / 8)))
    for i, sen in enumerate(scene.contact_sensors):
        problem = sensor_rate_problem(sen.rate_hz, fps)  # scenes built in code skip validation
        if problem:
            raise TwinError(f"contact_sensors[{i}].rate_hz: {problem}")
        if sen.rate_hz >= fps:
            over = math.lcm(over, round(sen.rate_hz / fps))
    return over


def sensor_records(
    scene: Scene,
    model: FEModel,
    basis: ModalBasis,
    t: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    p: np.ndarray,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Samples of every virtual contact sensor, with its seeded noise.

    Parameters
    ----------
    scene : Scene
        The sensors (node, axis, rate, noise).
    model, basis : FEModel, ModalBasis
        The structure and its modes.
    t : (T,) ndarray
        Solver times.
    q, qdot, p : (T, n) ndarray
        Modal coordinates, velocities and forces (accelerations follow from the equation of
        motion).

    Returns
    -------
    dict
        Sensor name → (times, values): m/s² for accelerometers, m for lasers.
    """
    out = {}
    rng = np.random.default_rng(scene.load.seed if scene.load else 0)
    dt = t[1] - t[0] if len(t) > 1 else 1.0
    for sen in scene.contact_sensors:
        n = model.node(sen.node)
        axis = np.asarray(sen.axis, float) / np.linalg.norm(sen.axis)
        gain = basis.shapes[6 * n : 6 * n + 3].T @ axis  # (modes,)
        step = max(1, round(1.0 / (sen.rate_hz * dt)))
        if sen.kind == "accelerometer":
            acc = p - 2 * basis.damping_ratios * basis.omega * qdot - basis.omega**2 * q
            values = acc[::step] @ gain
        else:
            values = q[::step] @ gain
        values = values + rng.normal(0.0, sen.noise_rms, size=values.shape)
        out[sen.name] = (t[::step], values)
    return out


def modal_forces(
    scene: Scene, model: FEModel, basis: ModalBasis, times_s: np.ndarray
) -> np.ndarray:
    """Modal forces p(t) = Φᵀ F(t) of the scene's load case (tap, ambient or vehicles).

    Parameters
    ----------
    scene : Scene
        The load case.
    model : FEModel
        Node positions (moving axle loads are spread over the deck's longitudinal lines).
    basis : ModalBasis
        Mode shapes.
    times_s : (T,) ndarray
        Solver times.

    Returns
    -------
    (T, n) ndarray
    """
    load = scene.load
    n = basis.shapes.shape[1]
    if load is None or load.kind == "none":
        return np.zeros((len(times_s), n))
    if load.kind == "tap":
        if not load.tap_nodes:
            raise TwinError("load.tap_nodes: name the tapped nodes")
        nodes = [model.node(name) for name in load.tap_nodes]  # checked by build_model
        pulse = load.tap_force_n * half_sine_pulse(times_s, load.tap_time_s, load.tap_duration_s)
        return nodal_modal_force(basis.shapes, nodes, np.array(load.tap_direction), pulse)
    if load.kind == "ambient":
        nodes = [
            i for nm, i in model.node_names.items() if nm.startswith(load.ambient_nodes_prefix)
        ]
        if not nodes:
            raise TwinError(
                f"load.ambient_nodes_prefix: no node name starts with {load.ambient_nodes_prefix!r}"
            )
        return ambient_modal_force(basis.shapes, nodes, times_s, load.ambient_rms_n, seed=load.seed)
    lines = longitudinal_lines(model, ("girder", "edge", "lower_"))
    if not lines:
        raise TwinError(
            "load.vehicles: the structure has no line of nodes along the bridge for the "
            "axles to run on (nodes named girder…/edge…/lower_…, or three or more nodes in a row)"
        )
    st = scene.structure
    z0, z1 = st.origin_m[2], st.origin_m[2] + st.length_m
    out = np.zeros((len(times_s), n))
    for veh in load.vehicles:
        cls = VEHICLE_CLASSES[veh.vehicle_class]
        start = z0 if veh.direction == 1 else z1
        # only the samples while some axle is on the span carry load
        on_span = (st.length_m + max(cls.axle_offsets_m)) / veh.speed_m_s
        lo, hi = np.searchsorted(times_s, [veh.entry_time_s, veh.entry_time_s + on_span])
        if hi <= lo:
            continue
        t = times_s[lo:hi]
        z = axle_positions(
            cls,
            t,
            entry_time_s=veh.entry_time_s,
            speed_m_s=veh.speed_m_s,
            start_z_m=start,
            direction=veh.direction,
        )
        out[lo:hi] += moving_load_modal_force(
            model, basis.shapes, lines, z, cls.axle_loads_n, veh.lane_x_m
        )
    return out


def record_bytes(scene: Scene) -> float:
    """Memory the simulation of ``scene``'s record needs, estimated before anything is
    built: modal force, coordinate and velocity at every internal step, and the markers'
    displacements at every frame (float64)."""
    load = scene.load
    frames = (load.duration_s if load is not None else 1.0) * scene.camera.frame_rate_hz
    steps = frames * internal_oversampling(scene)
    modes = scene.structure.modes if scene.structure is not None else 0
    return 8.0 * (4 * steps * modes + 2 * frames * len(scene.markers) * 3 + 2 * steps)


def simulate(
    scene: Scene,
    *,
    progress: Callable[[int, int], None] | None = None,
    keep_nodes: bool | None = None,
) -> tuple[GroundTruth, FEModel, ModalBasis]:
    """Solve the scene's load case by modal superposition and return the ground truth.

    Parameters
    ----------
    progress : callable, optional
        Called as ``progress(done, total)`` while the record is computed.
    keep_nodes : bool, optional
        Store all node displacements (default: when they fit in ``NODE_HISTORY_LIMIT``).
    """
    if scene.structure is None:
        raise TwinError("structure: the scene has no [structure] section to simulate")
    require_memory(
        record_bytes(scene),
        "load.duration_s",
        "the record",
        "shorten it (or lower the frame rate)",
    )
    model = build_model(scene)
    basis = scene_modes(scene, model)
    load = scene.load
    fps = scene.camera.frame_rate_hz
    duration = load.duration_s if load is not None else 1.0
    frames = round(duration * fps)
    over = internal_oversampling(scene)
    dt = 1.0 / (fps * over)
    t_int = np.arange(frames * over) * dt
    chunks = 4
    if progress:
        progress(0, chunks)
    p = modal_forces(scene, model, basis, t_int)
    if progress:
        progress(1, chunks)
    q_int, qdot = modal_response(basis.omega, basis.damping_ratios, p, dt)
    sensors = sensor_records(scene, model, basis, t_int, q_int, qdot, p)
    q = q_int[::over]
    if progress:
        progress(2, chunks)
    shapes_m = marker_shapes(model, basis.shapes, scene.markers)
    disp = np.einsum("mdn,tn->tmd", shapes_m, q)
    if progress:
        progress(3, chunks)
    n_nodes = len(model.nodes)
    if keep_nodes is None:
        keep_nodes = frames * n_nodes * 3 <= NODE_HISTORY_LIMIT
    nodes = None
    if keep_nodes:
        tr = basis.shapes.reshape(n_nodes, 6, -1)[:, :3, :]
        nodes = np.einsum("kdn,tn->tkd", tr, q)
    if progress:
        progress(4, chunks)
    gt = GroundTruth(
        times_s=np.arange(frames) / fps,
        marker_ids=np.array([m.id for m in scene.markers]),
        marker_rest_m=np.array([m.position_m for m in scene.markers]),
        marker_displacement_m=disp,
        modal_coordinates=q,
        frequencies_hz=basis.frequencies_hz,
        kinds=basis.kinds,
        damping_ratios=basis.damping_ratios,
        node_displacement_m=nodes,
        sensors=sensors,
    )
    return gt, model, basis
