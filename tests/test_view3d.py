"""3-D views: the folded chief rays obey the mirror geometry; the PNGs are drawn."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from twin.optics.layout import scene_layout
from twin.optics.view import mirror_chain
from twin.report.view3d import folded_ray, report_views
from twin.scene import load_scene
from twin.structure.build import build_model, scene_modes


def test_folded_rays_are_the_optical_paths():
    """Each ray drawn for a left-side marker bends on both mirror planes and is as long
    as the marker's optical path (mirrors are isometries)."""
    sc = load_scene("dual_side_truss")
    paths = {m.id: m.optical_path_m for m in scene_layout(sc).markers}
    cam = np.asarray(sc.camera.position_m, float)
    for mk in sc.markers:
        chain = mirror_chain(sc, mk)
        pts = folded_ray(cam, np.asarray(mk.position_m, float), chain)
        assert len(pts) == len(chain) + 2
        for p, m in zip(pts[1:-1], chain, strict=True):
            assert m.unit_normal @ (p - np.asarray(m.center_m)) == pytest.approx(0, abs=1e-9)
        length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
        assert length == pytest.approx(paths[mk.id], rel=1e-9)


def test_report_views_render_off_screen(tmp_path):
    sc = load_scene("dual_side_truss")
    model = build_model(sc)
    files = report_views(sc, model, scene_modes(sc, model), tmp_path)
    assert [f.name for f in files] == ["setup_3d.png", "modes_3d.png"]
    for f in files:
        img = cv2.imread(str(f))
        assert img is not None and img.shape[0] >= 600
        assert (img.min(axis=2) < 200).mean() > 0.003  # something drawn on the white ground
