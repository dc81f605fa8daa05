"""Off-screen 3-D views (pyvista): the set-up — structure, markers, camera, its view
rays and the mirrors — and the FE mode shapes, as PNG files for the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.optics.layout import SceneLayout
from twin.scene.models import Scene
from twin.structure.model import FEModel
from twin.structure.modes import ModalBasis


def _pyvista():
    import os

    if not os.environ.get("DISPLAY"):
        # no X server: ask VTK for its EGL window at once instead of trying X first and
        # printing "bad X server connection" on every run
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    try:
        import pyvista as pv
    except ImportError as exc:  # pragma: no cover - pyvista is a dependency
        raise TwinError(f"3-D views need pyvista ({exc}): pip install pyvista") from None
    pv.OFF_SCREEN = True
    return pv


def _frame_lines(pv, xyz: np.ndarray, model: FEModel):
    cells = np.array([[2, m.n1, m.n2] for m in model.members], dtype=np.int64).ravel()
    return pv.PolyData(np.asarray(xyz, float), lines=cells)


def _mirror_quad(pv, center, normal, size):
    from twin.render.geometry import orientation_to

    a, b, _ = orientation_to(np.asarray(normal, float)).T  # in-plane axes, then the normal
    w, h = size
    c = np.asarray(center, float)
    pts = [c + s * w / 2 * a + t * h / 2 * b for s, t in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return pv.PolyData(np.array(pts), faces=np.array([4, 0, 1, 2, 3]))


def folded_ray(camera_m: np.ndarray, marker_m: np.ndarray, chain: list) -> np.ndarray:
    """Points of the chief ray from the camera to a marker through its mirrors (ordered
    from the camera): the straight line to the unfolded image, bent at each mirror."""
    from twin.optics.mirrors import unfold_points

    pts = [np.asarray(camera_m, float)]
    target = unfold_points(marker_m, chain)
    for k, m in enumerate(chain):
        n, c = m.unit_normal, np.asarray(m.center_m, float)
        d = target - pts[-1]
        s = float(n @ (c - pts[-1])) / float(n @ d)
        pts.append(pts[-1] + s * d)
        target = unfold_points(marker_m, chain[k + 1 :])
    pts.append(np.asarray(marker_m, float))
    return np.array(pts)


def setup_view(
    scene: Scene,
    model: FEModel,
    path: Path,
    *,
    size=(1000, 600),
    layout: SceneLayout | None = None,
) -> Path:
    """The structure (members), markers (coloured by side), the camera with a ray to each
    marker's image (through its mirrors) and the mirrors, seen obliquely from behind the
    camera (``layout``: the scene's optical layout where the caller has it)."""
    from twin.optics.layout import scene_layout

    chains = (layout or scene_layout(scene)).chains
    pv = _pyvista()
    p = pv.Plotter(off_screen=True, window_size=size)
    p.set_background("white")
    p.add_mesh(_frame_lines(pv, np.array(model.nodes), model), color="grey", line_width=2)
    cam = np.asarray(scene.camera.position_m, float)
    span = np.ptp(np.array(model.nodes), axis=0).max()
    r = max(span / 150, 0.01)
    for mk, chain in zip(scene.markers, chains, strict=True):
        pos = np.asarray(mk.position_m, float)
        colour = "tab:red" if mk.side == "right" else "tab:blue"
        p.add_mesh(pv.Sphere(radius=r, center=pos), color=colour)
        pts = folded_ray(cam, pos, list(chain))
        p.add_mesh(pv.lines_from_points(pts), color=colour, opacity=0.35)
    look = np.asarray(scene.camera.look_at_m, float) - cam
    p.add_mesh(
        pv.Cone(center=cam, direction=look, height=3 * r * 4, radius=2 * r * 2), color="black"
    )
    for m in scene.mirrors:
        p.add_mesh(
            _mirror_quad(pv, m.center_m, m.normal, m.size_m), color="lightskyblue", opacity=0.6
        )
    p.add_axes()
    centre = (np.array(model.nodes).mean(axis=0) + cam) / 2
    p.camera_position = [
        tuple(centre + np.array([1.0, 0.8, -0.35]) * span),
        tuple(centre),
        (0, 1, 0),
    ]
    p.reset_camera()  # keep the direction, fit the camera, mirrors and bridge
    p.camera.zoom(1.6)
    p.screenshot(str(path))
    p.close()
    return path


def mode_views(
    model: FEModel, basis: ModalBasis, path: Path, *, modes: int = 4, size=(1200, 700)
) -> Path:
    """The first ``modes`` global modes (local member modes skipped), each deformed and
    coloured by |displacement|, in a grid."""
    pv = _pyvista()
    xyz = np.array(model.nodes, float)
    span = np.ptp(xyz, axis=0).max()
    picks = [i for i, k in enumerate(basis.kinds) if k != "local"][:modes]
    cols = 2
    rows = int(np.ceil(len(picks) / cols))
    p = pv.Plotter(off_screen=True, window_size=size, shape=(rows, cols))
    p.set_background("white")
    for n, i in enumerate(picks):
        p.subplot(n // cols, n % cols)
        u = basis.shapes[:, i].reshape(-1, 6)[:, :3]
        scale = 0.08 * span / max(np.abs(u).max(), 1e-12)
        mesh = _frame_lines(pv, xyz + scale * u, model)
        mesh["|u|"] = np.linalg.norm(u, axis=1)
        p.add_mesh(_frame_lines(pv, xyz, model), color="lightgrey", line_width=1)
        p.add_mesh(mesh, scalars="|u|", cmap="viridis", line_width=3, show_scalar_bar=False)
        p.add_text(
            f"mode {i + 1}: {basis.frequencies_hz[i]:.2f} Hz ({basis.kinds[i]})",
            font_size=9,
            color="black",
        )
        p.camera_position = [
            tuple(xyz.mean(axis=0) + np.array([span * 0.7, span * 0.45, -span * 0.6])),
            tuple(xyz.mean(axis=0)),
            (0, 1, 0),
        ]
        p.reset_camera()
    p.screenshot(str(path))
    p.close()
    return path


def report_views(
    scene: Scene,
    model: FEModel,
    basis: ModalBasis,
    out_dir: Path,
    *,
    layout: SceneLayout | None = None,
) -> list[Path]:
    """``setup_3d.png`` and ``modes_3d.png`` in ``out_dir``."""
    return [
        setup_view(scene, model, out_dir / "setup_3d.png", layout=layout),
        mode_views(model, basis, out_dir / "modes_3d.png"),
    ]
