"""The layout planner: the thesis's own examples, honest failures, and its predictions
against what the twin measures."""

from __future__ import annotations

import json
import statistics

import pytest

from twin.optics.dof import depth_of_field
from twin.planner import (
    balanced_focus_m,
    marker_capacity,
    plan,
    predictions,
    smallest_f_number,
)
from twin.scene import load_scene


def test_thesis_examples():
    # §3.2.3: 18 or more 8 mm markers in a line on the 2048-px sensor (f 410 mm, F/32, 9.3 m)
    assert marker_capacity(0.41, 32, 9.3, 0.008, 7.3, 11.3, 5.5e-6, 2048) >= 18
    # the 4 m model (7.3–11.3 m) covered at 40 px: F/22 focused at the balanced 8.87 m
    d = balanced_focus_m(7.3, 11.3)
    assert d == pytest.approx(8.87, abs=0.01)
    f22 = smallest_f_number(0.41, d, 7.3, 11.3, 40 * 5.5e-6)
    near, far, _ = depth_of_field(0.41, f22, d, 40 * 5.5e-6)
    assert f22 == 22.0 and near <= 7.3 and far >= 11.3
    # the 20 m bridge at 50 m (40–60 m, f 800 mm): F/16 suffices at 40 px
    assert smallest_f_number(0.8, balanced_focus_m(40, 60), 40, 60, 40 * 5.5e-6) == 16.0


def test_plan_for_the_dual_side_truss():
    p = plan(load_scene("dual_side_truss"))
    assert p.problems == []
    assert p.near_m <= 7.095 and p.far_m >= 11.729
    assert p.f_number == 32.0  # F/22 would blur the nearest marker by 40.6 px
    assert all(r["blur_px"] <= 40 for r in p.markers)


def test_plan_says_plainly_when_nothing_works():
    sc = load_scene("dual_side_truss")
    sc = sc.model_copy(update={"lens": sc.lens.model_copy(update={"permissible_blur_px": 2.0})})
    p = plan(sc)
    assert p.problems and p.problems[0].startswith("no F-number up to F/64 keeps 7.10–11.73 m")


def test_predicted_noise_against_the_main_job(cli, tmp_path):
    """Predicted displacement resolution against the RMSE `twin run` measures: the median
    over all marker axes within a factor of 1.5 (per marker it ranges about 0.3–2×: the
    binarised centroid's pixel locking depends on each marker's blur and position)."""
    from twin.scene import save_scene

    sc = load_scene("cc_truss")
    sc = sc.model_copy(update={"load": sc.load.model_copy(update={"duration_s": 4.0})})
    path = save_scene(sc, tmp_path / "cc.toml")
    assert cli("run", str(path), "--out", str(tmp_path / "run"), "--spp", "32").code == 0
    measured = json.loads((tmp_path / "run" / "summary.json").read_text())["markers"]
    pred = {r["id"]: r["resolution_mm"] for r in predictions(sc)}
    ratios = [m["rmse_mm"] / pred[m["marker"]] for m in measured]
    assert 1 / 1.5 <= statistics.median(ratios) <= 1.5


def test_plan_command(cli):
    res = cli("plan", "dual_side_truss", "--json")
    assert res.code == 0
    data = json.loads(res.out)
    assert data["marker_capacity"] >= 18 and len(data["markers"]) == 18
    assert {
        "apparent_diameter_px",
        "blur_px",
        "sf_lateral_mm_per_px",
        "peak_dn",
        "resolution_mm",
    } <= set(data["markers"][0])
