"""The layout planner: the thesis's own examples, honest failures, and its predictions
against what the twin measures."""

from __future__ import annotations

import json
import statistics

import numpy as np
import pytest

from twin.optics.dof import depth_of_field
from twin.plan.planner import (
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
    assert all(r.blur_px <= 40 for r in p.markers)


def test_plan_says_plainly_when_nothing_works():
    sc = load_scene("dual_side_truss")
    sc = sc.model_copy(update={"lens": sc.lens.model_copy(update={"permissible_blur_px": 2.0})})
    p = plan(sc)
    assert p.problems and p.problems[0].startswith("no F-number up to F/64 keeps 7.10–11.73 m")


def test_predicted_noise_against_the_main_job(cli, tmp_path):
    """Predicted displacement resolution against the RMSE `twin run` measures (64 spp) on
    the thesis's corner-cube truss: along the motion (vertical) at least 7 of the 9
    markers within a factor of 1.5 and all within 2 (each RMSE includes its rest frame's
    own random error), and the median over all axes within 1.5. (The in-focus marker's
    lateral axis barely moves, so its sharp-edge locking is smaller than predicted.)
    One record's per-marker ratio is itself noisy: over seeds 0, 1, 2 and two noise
    streams (before and after the windowed fast path) the ratios spread 0.65–1.77, with
    9, 9, 8, 7, 9, 9 of 9 within 1.5 and all six runs within 2."""
    from twin.scene import save_scene

    sc = load_scene("cc_truss")
    sc = sc.model_copy(update={"load": sc.load.model_copy(update={"duration_s": 4.0})})
    path = save_scene(sc, tmp_path / "cc.toml")
    assert cli("run", str(path), "--out", str(tmp_path / "run"), "--spp", "64").code == 0
    measured = json.loads((tmp_path / "run" / "summary.json").read_text())["markers"]
    rows = {r.id: r for r in predictions(sc)}
    fiducial = {m.id for m in sc.markers if m.fiducial}

    def ratio(m):
        r = rows[m["marker"]]
        sf = r.sf_vertical_mm_per_px if m["axis"] == "vertical" else r.sf_lateral_mm_per_px
        scatter = r.resolution_mm / max(r.sf_lateral_mm_per_px, r.sf_vertical_mm_per_px)
        return m["rmse_mm"] / (sf * scatter)

    vertical = [ratio(m) for m in measured if m["axis"] == "vertical"]
    assert sum(1 / 1.5 <= r <= 1.5 for r in vertical) >= 7, vertical
    assert all(0.5 <= r <= 2.0 for r in vertical), vertical
    static = [ratio(m) for m in measured if m["marker"] in fiducial and m["axis"] == "vertical"]
    assert len(static) == 2 and all(0.5 <= r <= 2.0 for r in static)
    assert 1 / 1.5 <= statistics.median([ratio(m) for m in measured]) <= 1.5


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
    # an indoor scene without [atmosphere]: no haze figure, the reason instead (not 0.0)
    row = data["markers"][0]
    assert row["haze_mm"] is None and "no [atmosphere]" in row["haze_note"]
    assert row["resolution_mm"] > 0
    text = cli("plan", "dual_side_truss")
    assert "haze mm -: no [atmosphere] in the scene" in text.out
    field = json.loads(cli("plan", "field_girder", "--json").out)["markers"]
    assert all(r["haze_note"] is None for r in field)
    assert all(r["haze_mm"] > 0.03 for r in field[1:])  # the overcast default, 1e-15
    assert field[0]["haze_mm"] == 0.0  # the Eq. 4.1 fiducial, less itself


def test_search_picks_the_thesis_lens_for_the_dual_side_truss():
    """Of 300/410/600 mm, 600 mm pushes 11 markers out of the 752-px ROI and 300 mm
    measures coarser: the thesis's 410 mm is chosen."""
    from twin.plan.search import search_layout

    s = search_layout(load_scene("dual_side_truss"), focal_lengths_m=(0.3, 0.41, 0.6))
    by = {c.focal_length_m: c for c in s.candidates}
    assert s.best.focal_length_m == 0.41 and not s.best.problems
    assert any("outside the region of interest" in q for q in by[0.6].problems)
    assert by[0.6].mean_resolution_mm is None  # markers lost: no mean
    # the scaling factor grows as 1/f (1.37×); the smaller images' scatter in px changes
    # with them (fewer edge pixels, other blur), so the mm figure is not exactly ∝ 1/f
    ratio = by[0.3].mean_resolution_mm / by[0.41].mean_resolution_mm
    assert 1.15 < ratio < 1.5


def test_offsets_separate_overlapping_images():
    from twin.plan.checks import measurability_problems
    from twin.plan.search import _overlap_pairs, propose_offsets, search_layout

    cc = load_scene("cc_truss")
    packed = tuple(  # on their nodes, jigs carrying them along the span to 12 cm apart
        m.model_copy(update={"jig_offset_m": (0.0, 0.0, 9.0 + 0.12 * i - m.attach_m[2])})
        for i, m in enumerate(cc.markers)
    )
    sc = cc.model_copy(update={"markers": packed})
    assert len(_overlap_pairs(sc)) >= 7  # 12 cm apart: every neighbour overlaps
    fixed, rows = propose_offsets(sc)
    assert _overlap_pairs(fixed) == [] and measurability_problems(fixed) == []
    # each image kept off its neighbours' tracking windows (image + 12 px + its motion in
    # the tap, ~10 px): neighbours ~13 mm apart sideways at ~0.1 mm/px, a few cm at most
    assert all(abs(r["moved_mm"]) < 40 for r in rows)
    signs = {np.sign(r["moved_mm"]) for r in rows}
    assert signs == {-1.0, 1.0}  # alternating sides
    s = search_layout(sc)
    assert not s.best.problems and s.best.offsets


def test_plan_command_search_and_write(cli, tmp_path):
    out = tmp_path / "chosen.toml"
    r = cli(
        "plan",
        "cc_truss",
        "--focal-lengths-m",
        "0.3,0.41",
        "--camera-m",
        "0,0.75,0",
        "--write",
        str(out),
        "--json",
    )
    assert r.code == 0
    res = json.loads(r.out)
    assert res["focal_length_m"] == 0.41 and len(res["candidates"]) == 2
    chosen = load_scene(out)
    assert chosen.lens.focal_length_m == 0.41 and chosen.lens.f_number == res["f_number"]
    r = cli("plan", "cc_truss", "--camera-m", "1,2")
    assert r.code == 2 and "--camera-m: '1,2' needs 3 numbers" in r.err
    r = cli("plan", "cc_truss", "--focal-lengths-m", "0.3,-1")
    assert r.code == 2 and "must be > 0" in r.err


def _beside(offset_m: float):
    """cc_truss with marker 3 moved beside marker 2 (2 cm further, ``offset_m`` lateral):
    1.5 s of the tap."""
    sc = load_scene("cc_truss")
    m = list(sc.markers)
    a = m[2].attach_m
    m[3] = m[3].model_copy(update={"attach_m": (a[0] + offset_m, a[1], a[2] + 0.02)})
    load = sc.load.model_copy(update={"duration_s": 1.5})
    return sc.model_copy(update={"markers": tuple(m), "load": load})


def test_plan_and_run_agree_on_tracking_windows(cli, tmp_path, monkeypatch):
    """Two images 8 px apart do not overlap [Eq. (3.6)], but each reaches into the other's
    tracking window (image + 12 px + the record's motion): the plan says so and exits 1,
    the run refuses, and forced, it loses both markers in every frame (at_roi_edge) — as
    the plan said. 31 px apart the plan finds nothing and the run tracks both in every
    frame."""
    from twin.jobs.main import run_scene
    from twin.render.params import RenderParams
    from twin.scene import save_scene

    monkeypatch.setenv("TWIN_FRAME_WORKERS", "1")
    close = save_scene(_beside(0.0105), tmp_path / "close.toml")
    res = cli("plan", str(close), "--no-offsets")
    text = " ".join(res.out.split())
    assert res.code == 1 and "px into marker 2's tracking window" in text
    assert "offset one of them laterally by at least" in text
    fixed = cli("plan", str(close), "--write", str(tmp_path / "fixed.toml"))  # offsets found
    assert fixed.code == 0 and "jig_offset_m" in fixed.out
    refused = cli("run", str(close), "--out", str(tmp_path / "refused"))
    assert refused.code == 2 and "tracking window" in refused.err
    assert not (tmp_path / "refused").exists()
    for offset, lost in ((0.0105, True), (0.013, False)):
        summary = run_scene(
            _beside(offset), tmp_path / f"r{offset}", RenderParams(spp=4), force=True
        )
        pair = [s for s in summary.markers if s.marker in (2, 3)]
        if lost:
            assert all(s.frames == 0 and "at_roi_edge in 360 of 360" in s.reason for s in pair)
            assert any("tracking window" in p for p in summary.problems)
        else:
            assert all(s.frames == 360 for s in pair)
            assert not any("tracking window" in p for p in summary.problems)
