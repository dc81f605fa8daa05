"""A structure given by its modes (``[structure] kind = "modal"``): another FE tool's
natural frequencies and mode shapes at its nodes, read from a file.

Two formats:

- **UFF** (``.uff``, ``.unv``; SAP2000, ABAQUS, ANSYS, MEscope, ARTeMIS and OpenSees
  post-processors write it): the nodes as dataset 2411 or 15 (node id → x, y, z), one
  dataset 55 per mode (normal mode, 3-DOF translation): frequency, viscous damping ratio,
  modal mass and the shape's X, Y, Z at each node; an optional 164 must be SI (metres).
- **JSON**: ``{"nodes": [{"name": "A", "xyz_m": [x, y, z]}, …], "modes": [{"frequency_hz":
  f, "damping_ratio": ζ (optional), "modal_mass_kg": m (optional), "shape": {"A": [ux, uy,
  uz], …}}, …]}`` — a node a mode does not name does not move in it.

Coordinates are the scene's world frame (x lateral, y up, z along the bridge), metres. The
loads act through the shapes, so their scale matters: shapes are taken as mass-normalised
(Φᵀ M Φ = 1, kg^-1/2), or divided by √(modal mass) where the file gives a modal mass (> 0).
A damping ratio of 0 or none means "not given" (the scene's ``damping_ratio`` then).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.fileio import read_json


@dataclass(frozen=True)
class ModalModel:
    """The modes of a structure at its nodes."""

    node_names: tuple[str, ...]
    xyz_m: np.ndarray  # (N, 3)
    frequencies_hz: np.ndarray  # (n,), ascending
    damping_ratios: np.ndarray  # (n,), NaN where the file gives none
    shapes: np.ndarray  # (N, 3, n) mass-normalised translations


def read_modal_file(path: str | os.PathLike[str]) -> ModalModel:
    """The modal model in ``path`` (UFF or JSON, the module's description), or a one-line
    TwinError naming the file and what is wrong."""
    p = Path(path)
    if not p.is_file():
        raise TwinError(f"{p}: no such modal file")
    st = p.stat()
    return _read(str(p.resolve()), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=8)
def _read(path: str, _mtime_ns: int, _size: int) -> ModalModel:
    """:func:`read_modal_file`, cached while the file is unchanged."""
    if Path(path).suffix.lower() == ".json":
        nodes, modes = _from_json(path)
    else:
        nodes, modes = _from_uff(path)
    return _assemble(path, nodes, modes)


def _assemble(path: str, nodes: dict[str, np.ndarray], modes: list[tuple]) -> ModalModel:
    """Check and stack (name → xyz, [(f, ζ, modal mass, {name: (ux, uy, uz)})])."""
    if not nodes:
        raise TwinError(f"{path}: no nodes")
    if not modes:
        raise TwinError(f"{path}: no modes")
    names = tuple(nodes)
    index = {n: i for i, n in enumerate(names)}
    freqs, zetas = [], []
    shapes = np.zeros((len(names), 3, len(modes)))
    for j, (f, zeta, mass, shape) in enumerate(modes):
        if not (np.isfinite(f) and f > 0):
            raise TwinError(f"{path}: mode {j + 1}: frequency {f!r} is not a positive number")
        if not np.isfinite(mass) or mass < 0:
            raise TwinError(f"{path}: mode {j + 1}: modal mass {mass!r} is not >= 0")
        for name, u in shape.items():
            if name not in index:
                raise TwinError(f"{path}: mode {j + 1}: node {name!r} is not among the nodes")
            if not np.all(np.isfinite(u)):
                raise TwinError(f"{path}: mode {j + 1}: node {name!r}: a shape is not finite")
            shapes[index[name], :, j] = u
        if not np.any(shapes[:, :, j]):
            raise TwinError(f"{path}: mode {j + 1}: the shape is zero at every node")
        if mass > 0:
            shapes[:, :, j] /= np.sqrt(mass)
        freqs.append(float(f))
        zetas.append(float(zeta) if zeta is not None and zeta > 0 else np.nan)
    order = np.argsort(freqs, kind="stable")
    xyz = np.array([nodes[n] for n in names], float)
    return ModalModel(
        names, xyz, np.array(freqs)[order], np.array(zetas)[order], shapes[:, :, order]
    )


def _from_json(path: str) -> tuple[dict, list]:
    """Nodes and modes of a JSON modal model, each field checked."""
    data = read_json(path, "modal file")

    def fail(where: str, why: str) -> TwinError:
        return TwinError(f"{path}: {where}: {why}")

    if not isinstance(data, dict) or set(data) - {"nodes", "modes", "units"}:
        raise fail("top level", "needs 'nodes' and 'modes' (and nothing else but 'units')")
    if data.get("units", "SI") != "SI":
        raise fail("units", f"{data['units']!r}: only SI (metres) is read")
    nodes = {}
    for i, n in enumerate(_list(data.get("nodes"), fail, "nodes")):
        if not isinstance(n, dict) or set(n) != {"name", "xyz_m"} or not isinstance(n["name"], str):
            raise fail(f"nodes[{i}]", "needs exactly a 'name' (text) and 'xyz_m'")
        if n["name"] in nodes:
            raise fail(f"nodes[{i}].name", f"duplicate node name {n['name']!r}")
        nodes[n["name"]] = _vector(n["xyz_m"], fail, f"nodes[{i}].xyz_m")
    modes = []
    allowed = {"frequency_hz", "damping_ratio", "modal_mass_kg", "shape"}
    for j, m in enumerate(_list(data.get("modes"), fail, "modes")):
        if not isinstance(m, dict) or not {"frequency_hz", "shape"} <= set(m) <= allowed:
            raise fail(f"modes[{j}]", f"needs frequency_hz and shape (allowed: {sorted(allowed)})")
        if not isinstance(m["shape"], dict):
            raise fail(f"modes[{j}].shape", "is not a table of node name → [ux, uy, uz]")
        shape = {k: _vector(v, fail, f"modes[{j}].shape.{k}") for k, v in m["shape"].items()}
        keys = ("frequency_hz", "damping_ratio", "modal_mass_kg")
        f, zeta, mass = (_number(m.get(k, 0), fail, f"modes[{j}].{k}") for k in keys)
        modes.append((f, zeta, mass, shape))
    return nodes, modes


def _list(value, fail, where: str) -> list:
    if not isinstance(value, list) or not value:
        raise fail(where, "is not a non-empty list")
    return value


def _number(value, fail, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(where, f"{value!r} is not a number")
    return float(value)


def _vector(value, fail, where: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != 3:
        raise fail(where, f"{value!r} is not three numbers")
    return np.array([_number(v, fail, where) for v in value], float)


def _from_uff(path: str) -> tuple[dict, list]:
    """Nodes (2411/15) and normal modes (55) of a UFF file."""
    import pyuff

    try:
        sets = pyuff.UFF(path).read_sets()
    except Exception as exc:  # pyuff raises bare Exception on a malformed file
        raise TwinError(f"{path}: not a readable UFF file ({type(exc).__name__}: {exc})") from None
    sets = [sets] if isinstance(sets, dict) else list(sets)
    for s in sets:
        if s.get("type") == 164 and int(s.get("units_code", 1)) != 1:
            raise TwinError(f"{path}: dataset 164: units code {s['units_code']}: only SI is read")
    nodes = {}
    for s in sets:
        if s.get("type") in (15, 2411):
            for i, x, y, z in zip(s["node_nums"], s["x"], s["y"], s["z"], strict=True):
                nodes[str(int(i))] = np.array([x, y, z], float)
    modes = []
    for s in sets:
        if s.get("type") == 55 and s.get("analysis_type") == 2:
            ids = [str(int(i)) for i in s["node_nums"]]
            comp = np.stack([np.asarray(s.get(f"r{k}", np.zeros(len(ids))), float)
                             for k in (1, 2, 3)], axis=1)  # fmt: skip
            shape = dict(zip(ids, comp, strict=True))
            mass = float(s.get("modal_m", 0.0) or 0.0)
            modes.append((float(s["freq"]), float(s.get("modal_damp_vis", 0.0)), mass, shape))
    if not modes:
        raise TwinError(f"{path}: no normal-mode dataset (UFF 55, analysis type 2)")
    if not nodes:
        raise TwinError(f"{path}: no node dataset (UFF 2411 or 15)")
    return nodes, modes
