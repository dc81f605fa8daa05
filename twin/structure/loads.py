"""Loads as modal forces: hand taps, ambient noise and moving axle loads.

Every function returns p(t) = Φᵀ F(t), the force projected on the mass-normalised modes,
sampled at the given times, so the response solver never handles full DOF vectors.
"""

from __future__ import annotations

import numpy as np

from twin.structure.model import FEModel


def half_sine_pulse(times_s: np.ndarray, start_s: float, duration_s: float) -> np.ndarray:
    """A unit half-sine pulse sin(π(t − t₀)/τ) on [t₀, t₀ + τ], zero elsewhere.

    Parameters
    ----------
    times_s : ndarray
        Sample times.
    start_s, duration_s : float
        t₀ and τ.

    Returns
    -------
    ndarray
    """
    t = np.asarray(times_s, float) - start_s
    return np.where((t >= 0) & (t <= duration_s), np.sin(np.pi * t / duration_s), 0.0)


def nodal_modal_force(
    shapes: np.ndarray, nodes: list[int], direction: np.ndarray, history_n: np.ndarray
) -> np.ndarray:
    """Modal force of the same force history applied at several nodes along one direction.

    Parameters
    ----------
    shapes : (n_dof, n) ndarray
        Mode shapes.
    nodes : list of int
        Loaded nodes.
    direction : (3,) ndarray
        Force direction (normalised here).
    history_n : (T,) ndarray
        Force per node over time (N).

    Returns
    -------
    (T, n) ndarray
        history(t) · Σ_nodes φ(node)·d̂.
    """
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    gain = sum(shapes[6 * n : 6 * n + 3].T @ d for n in nodes)
    return np.asarray(history_n, float)[:, None] * gain[None, :]


def ambient_modal_force(
    shapes: np.ndarray,
    nodes: list[int],
    times_s: np.ndarray,
    rms_n: float,
    *,
    seed: int,
) -> np.ndarray:
    """Modal force of white Gaussian nodal forces (vertical and lateral, independent per node).

    Parameters
    ----------
    shapes : (n_dof, n) ndarray
        Mode shapes.
    nodes : list of int
        Loaded nodes.
    times_s : (T,) ndarray
        Sample times.
    rms_n : float
        RMS of each force component.
    seed : int
        Seed of the noise.

    Returns
    -------
    (T, n) ndarray
    """
    rng = np.random.default_rng(seed)
    t = len(times_s)
    out = np.zeros((t, shapes.shape[1]))
    for n in nodes:
        f = rng.normal(0.0, rms_n, size=(t, 2))
        out += f[:, :1] * shapes[6 * n + 1] + f[:, 1:] * shapes[6 * n + 0]
    return out


def longitudinal_lines(
    model: FEModel, prefix_filter: tuple[str, ...]
) -> list[tuple[float, np.ndarray]]:
    """Deck lines along the bridge: (lateral x, node indices sorted by z) per line.

    A line is the set of named nodes ``<line>_<k>`` whose name starts with one of
    ``prefix_filter`` (e.g. ``("girder", "edge")`` or ``("lower_",)``). A structure
    without such names (a custom one, another tool's modal model: nodes "1", "2", …) gets
    its lines from its geometry: the nodes grouped by lateral and vertical position (to
    1 cm), of each lateral position the group spanning farthest along the bridge (the
    lowest of equal ones), three nodes at least.
    """
    groups: dict[str, list[int]] = {}
    for name, idx in model.node_names.items():
        if name.startswith(prefix_filter):
            line = name.rsplit("_", 1)[0]
            groups.setdefault(line, []).append(idx)
    xyz = model.coords
    if not groups:
        return _geometric_lines(xyz)
    lines = []
    for idx in groups.values():
        arr = np.array(sorted(idx, key=lambda i: xyz[i, 2]))
        lines.append((float(np.mean(xyz[arr, 0])), arr))
    return sorted(lines, key=lambda item: item[0])


def _geometric_lines(xyz: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """:func:`longitudinal_lines` of unnamed nodes, from their positions."""
    levels: dict[tuple[float, float], list[int]] = {}
    for i, (x, y, _) in enumerate(xyz):
        levels.setdefault((round(float(x), 2), round(float(y), 2)), []).append(i)
    best: dict[float, tuple[float, float, list[int]]] = {}
    for (x, y), idx in levels.items():
        if len(idx) < 3:
            continue
        span = float(np.ptp(xyz[idx, 2]))
        if x not in best or (span, -y) > (best[x][0], -best[x][1]):
            best[x] = (span, y, idx)
    lines = [(x, np.array(sorted(idx, key=lambda i: xyz[i, 2]))) for x, (_, _, idx) in best.items()]
    return sorted(lines, key=lambda item: item[0])


def moving_load_modal_force(
    model: FEModel,
    shapes: np.ndarray,
    lines: list[tuple[float, np.ndarray]],
    axle_z_m: np.ndarray,
    axle_loads_n: np.ndarray,
    lane_x_m: float,
) -> np.ndarray:
    """Modal force of downward axle loads moving along a lane.

    Each axle load is shared between the two deck lines either side of the lane (lever
    rule) and, along each line, between the two nodes either side of the axle (linear
    shape functions). Axles off the span contribute nothing.

    Parameters
    ----------
    axle_z_m : (T, A) ndarray
        Axle positions along the bridge axis.
    axle_loads_n : (A,) ndarray
        Axle loads (positive = weight).
    """
    xs = np.array([x for x, _ in lines])
    if len(lines) == 1:
        shares = [(1.0, lines[0])]
    else:
        j = int(np.clip(np.searchsorted(xs, lane_x_m) - 1, 0, len(xs) - 2))
        wr = float(np.clip((lane_x_m - xs[j]) / (xs[j + 1] - xs[j]), 0.0, 1.0))
        shares = [(1 - wr, lines[j]), (wr, lines[j + 1])]
    xyz = model.coords
    z = np.asarray(axle_z_m, float)
    out = np.zeros((z.shape[0], shapes.shape[1]))
    for weight, (_, nodes) in shares:
        if weight == 0:
            continue
        zn = xyz[nodes, 2]
        phi_y = shapes[6 * nodes + 1]  # (nodes, modes)
        on = (z >= zn[0]) & (z <= zn[-1])
        seg = np.clip(np.searchsorted(zn, z) - 1, 0, len(zn) - 2)
        xi = np.clip((z - zn[seg]) / (zn[seg + 1] - zn[seg]), 0.0, 1.0)
        for a, load in enumerate(np.asarray(axle_loads_n, float)):
            s, x = seg[:, a], xi[:, a]
            phi = (1 - x)[:, None] * phi_y[s] + x[:, None] * phi_y[s + 1]
            out -= weight * load * on[:, a, None] * phi
    return out
