"""Sweeps: spec parsing, case physics, streaming results, resume, failures, Dask."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twin.optics.dof import apparent_diameter, blur_diameter, focus_for_blur
from twin.scene import load_scene
from twin.sweep.case import case_scene, run_case
from twin.sweep.run import run_sweep
from twin.sweep.spec import SweepSpec, case_id, load_sweep

SWEEPS = Path(__file__).parents[1] / "sweeps"


@pytest.fixture(scope="module")
def base():
    return load_scene("cc_truss")


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


@settings(max_examples=60, deadline=None)
@given(
    d=st.floats(1.0, 100.0),
    blur_px=st.floats(0.0, 80.0),
    n=st.floats(2.0, 32.0),
)
def test_focus_for_blur_inverts_eq_3_4(d, blur_px, n):
    eps = blur_px * 5.5e-6
    focus = focus_for_blur(d, eps, 0.41, n)
    assert 0.41 < focus <= d * (1 + 1e-12)
    assert blur_diameter(d, 0.41, n, focus) == pytest.approx(eps, abs=1e-12)
    far = focus_for_blur(d, eps, 0.41, n, side="far")
    if blur_px * 5.5e-6 < 0.41**2 / (n * d):
        assert np.isfinite(far)
    if np.isfinite(far):
        assert far >= d * (1 - 1e-12) and blur_diameter(d, 0.41, n, far) == pytest.approx(
            eps, abs=1e-12
        )


def test_spec_cases_and_ids(tmp_path):
    spec, scene_path = load_sweep(SWEEPS / "accuracy_vs_blur.toml")
    assert scene_path.name == "cc_truss.toml"
    cases = spec.cases()
    assert len(cases) == 16 and {c["distance_m"] for c in cases} == {5.0, 10.0, 20.0, 40.0}
    assert len({case_id(c) for c in cases}) == 16
    assert case_id({"a": 0.1 + 0.2, "b": 1.0}) == case_id({"b": 1.0, "a": 0.3})
    opt, _ = load_sweep(SWEEPS / "optics_planning.toml")
    cases = opt.cases()
    assert len(cases) == 4 * 50
    d = np.array([c["distance_m"] for c in cases])
    assert d.min() >= 5.0 and d.max() <= 60.0 and len(set(d)) == 50
    assert opt.cases() == cases  # seeded


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('base_scene = "cc_truss"\nbogus = 1\n', "s.toml: bogus: unknown key"),
        ('base_scene = "cc_truss"\n[grid]\nheight_m = [1.0]\n', "grid.height_m: unknown parameter"),
        ('base_scene = "cc_truss"\nscores = ["speed"]\n', "scores.speed: unknown score"),
        ('base_scene = "cc_truss"\n[grid]\nf_number = []\n', "grid.f_number: needs at least"),
        ('base_scene = "nowhere"\n', "nowhere: no such scene file"),
        ("base_scene = \n", "not valid TOML"),
        ('kind = "optics"\n', "base_scene: required field is missing"),
    ],
)
def test_bad_sweep_files(tmp_path, cli, text, message):
    p = write(tmp_path, text)
    r = cli("sweep", str(p), "--out", str(tmp_path / "o"))
    assert r.code == 2 and message in r.err and "Traceback" not in r.err
    assert len(r.err.strip().splitlines()) == 1


def test_optics_case_is_the_closed_form(base):
    spec = SweepSpec(base_scene="cc_truss", kind="optics", marker=4)
    params = {"distance_m": 20.0, "f_number": 22.0, "blur_px": 25.0, "marker_diameter_m": 0.012}
    s = run_case(base, spec, params, seed=0)
    assert s["blur_px"] == pytest.approx(25.0, rel=1e-9)
    focus = s["focus_distance_m"]
    eq35 = apparent_diameter(20.0, 0.012, 0.41, 22.0, focus) / 5.5e-6
    assert s["apparent_diameter_px"] == pytest.approx(float(eq35), rel=1e-6)
    assert s["sf_mm_per_px"] == pytest.approx(20.0 * 5.5e-6 / 0.41 * 1e3, rel=2e-3)  # Eq. 2.6
    sc = case_scene(base, spec, params)
    assert len(sc.markers) == 1 and sc.markers[0].diameter_m == 0.012


def test_render_case_scores_against_the_motion(base):
    spec = SweepSpec(base_scene="cc_truss", marker=4, frames=20, spp=16, peak_dn=120.0)
    s = run_case(base, spec, {"distance_m": 10.0, "blur_px": 10.0}, seed=3)
    assert 110 <= s["peak_dn"] <= 135  # illuminator scaled to the asked plateau
    assert s["diameter_px"] == pytest.approx(s["apparent_diameter_px"], rel=0.1)
    assert s["rmse_px"] < 0.1 and s["rmse_mm"] < 0.015  # of a 0.5 mm (3.7 px) motion
    assert s["max_error_mm"] >= s["rmse_mm"] >= abs(s["bias_mm"])


def test_results_stream_resume_and_failures(tmp_path, base, cli):
    p = write(
        tmp_path,
        'base_scene = "cc_truss"\nkind = "optics"\nmarker = 4\n'
        "[grid]\ndistance_m = [0.2, 5.0, 10.0, 20.0]\nf_number = [11.0, 22.0]\n",
    )
    spec, _ = load_sweep(p)
    out = tmp_path / "out"

    def stop_after_three(finished, failed, total):
        if finished + failed == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, base, out, workers=0, progress=stop_after_three)
    assert len(list((out / "cases").glob("*.json"))) == 3
    res = run_sweep(spec, base, out, workers=0)
    # 0.2 m lies inside the focal length: those two cases fail, the other six finish
    assert res["cases"] == 8 and res["ran"] + res["skipped"] == 8 and res["failed"] == 2
    df = pq.read_table(out / "results.parquet").to_pandas()
    assert len(df) == 8
    bad = df[df.status == "failed"]
    assert (
        sorted(bad.distance_m) == [0.2, 0.2]
        and bad.error.str.contains("SceneError: case scene").all()
    )
    good = df[df.status == "ok"].set_index(["distance_m", "f_number"])
    assert good.loc[(10.0, 22.0), "sf_mm_per_px"] == pytest.approx(10 * 5.5e-3 / 0.41, rel=3e-3)
    again = run_sweep(spec, base, out, workers=0)
    assert again["skipped"] == 6 and again["ran"] == 2  # failed cases are retried
    r = cli("sweep", "plot", str(out), "--score", "blur_px")
    assert r.code == 0 and (out / "plots" / "blur_px_distance_m_f_number.png").stat().st_size > 5000
    # the map's cells are Eq. (3.4) at each distance and stop, written out here:
    # c = f²·|D − d| / (N·d·(D − f)) over the pitch; the failed 0.2 m column is blank
    from twin.sweep.plot import read_results, score_grid

    xs, ys, grid = score_grid(read_results(out)[0], "blur_px", "distance_m", "f_number")
    f, focus, pitch = 0.41, base.lens.focus_distance_m, base.sensor.pixel_pitch_m
    eq34 = f**2 * np.abs(focus - xs[None, :]) / (ys[:, None] * xs[None, :] * (focus - f)) / pitch
    assert list(xs) == [0.2, 5.0, 10.0, 20.0] and list(ys) == [11.0, 22.0]
    assert np.isnan(grid[:, 0]).all()
    np.testing.assert_allclose(grid[:, 1:], eq34[:, 1:], rtol=1e-9)
    other = write(tmp_path, 'base_scene = "cc_truss"\nkind = "optics"\n')
    r = cli("sweep", str(other), "--out", str(out))
    assert r.code == 2 and "different sweep" in r.err
    r = cli("sweep", "plot", str(tmp_path / "none"))
    assert r.code == 2 and "results.parquet: missing" in r.err


def test_dask_workers_give_the_plain_loop_results(tmp_path, base):
    """Two LocalCluster worker processes, each case seeded by its id: the same table."""
    text = (
        'base_scene = "cc_truss"\nmarker = 4\nframes = 8\nspp = 8\npeak_dn = 120.0\n'
        "[grid]\ndistance_m = [8.0, 16.0]\nblur_px = [0.0, 20.0]\n"
    )
    spec, _ = load_sweep(write(tmp_path, text))
    a = run_sweep(spec, base, tmp_path / "loop", workers=0)
    b = run_sweep(spec, base, tmp_path / "dask", workers=2)
    assert a["failed"] == b["failed"] == 0
    ta = pq.read_table(tmp_path / "loop" / "results.parquet").to_pandas()
    tb = pq.read_table(tmp_path / "dask" / "results.parquet").to_pandas()
    np.testing.assert_array_equal(ta.rmse_mm.values, tb.rmse_mm.values)
    pids = {json.loads(f.read_text())["pid"] for f in (tmp_path / "dask" / "cases").glob("*")}
    assert len(pids) == 2 and all(isinstance(p, int) for p in pids)  # both workers ran cases


def test_two_sweeps_on_one_client(tmp_path, base):
    """A running cluster serves sweep after sweep (the base scene is scattered under a
    fresh key each time; content-hashed keys raced their release: every case failed)."""
    from twin.jobs.cluster import local_cluster

    text = 'base_scene = "cc_truss"\nkind = "optics"\n[grid]\ndistance_m = [5.0, 10.0, 20.0]\n'
    spec, _ = load_sweep(write(tmp_path, text))
    client, cluster = local_cluster(1)
    try:
        for i in range(3):
            res = run_sweep(spec, base, tmp_path / f"run{i}", client=client)
            assert res["failed"] == 0 and res["ran"] == 3
    finally:
        client.close()
        cluster.close()


def test_scheduler_address_and_unreachable(tmp_path, base, cli):
    """--scheduler sends the cases to a running cluster; an address nobody answers is a
    one-line error."""
    from twin.jobs.cluster import local_cluster

    text = 'base_scene = "cc_truss"\nkind = "optics"\n[grid]\nf_number = [11.0, 22.0]\n'
    p = write(tmp_path, text)
    client, cluster = local_cluster(1)
    try:
        r = cli(
            "sweep",
            str(p),
            "--out",
            str(tmp_path / "o"),
            "--scheduler",
            cluster.scheduler_address,
            "--json",
        )
        assert r.code == 0 and json.loads(r.out)["ran"] == 2
    finally:
        client.close()
        cluster.close()
    r = cli("sweep", str(p), "--out", str(tmp_path / "o2"), "--scheduler", "tcp://127.0.0.1:9")
    assert r.code == 2 and "--scheduler: cannot reach tcp://127.0.0.1:9" in r.err


def test_heat_haze_sweep_has_a_cn2_column_and_the_haze_in_its_error(tmp_path, base):
    """sweeps/heat_haze.toml: Cn² 0 and 1e-14 at 30 and 100 m, 200 frames. At 100 m the
    haze (0.21 mm per axis, Kolmogorov) is far above the 0.1 mm without it; the planner's
    predicted resolution carries it too, and without haze it is the RMSE measured (0.89×:
    the binarised centroid's noise and locking over the case's 0.5 mm sinusoid, the mean over
    the image's sub-pixel placements — 0.048–0.111 mm over them, measured 0.084 mm)."""
    spec, _ = load_sweep(SWEEPS / "heat_haze.toml")
    res = run_sweep(spec, base, tmp_path / "out", workers=0)
    assert res["failed"] == 0 and res["cases"] == 4
    df = pq.read_table(tmp_path / "out" / "results.parquet").to_pandas()
    assert {"cn2_m23", "distance_m", "rmse_mm"} <= set(df.columns)
    at = {(r.cn2_m23, r.distance_m): r for r in df.itertuples()}
    assert at[(1e-14, 100.0)].rmse_mm > 1.5 * at[(0.0, 100.0)].rmse_mm
    assert (
        at[(1e-14, 100.0)].predicted_resolution_mm > 2.5 * at[(0.0, 100.0)].predicted_resolution_mm
    )
    # still air: the first-principles noise of the case's own motion against its RMSE
    still = at[(0.0, 100.0)]
    assert 1 / 1.5 <= still.rmse_mm / still.predicted_resolution_mm <= 1.5


def test_saturated_cases_are_not_scored(tmp_path, base, cli):
    """A case whose image reaches 255 DN has no error figure (NaN in the results, 'saturated'
    on the map) instead of looking best: the plateau asked for is above the full scale."""
    spec = SweepSpec(base_scene="cc_truss", marker=4, frames=6, spp=8, peak_dn=400.0)
    s = run_case(base, spec, {"distance_m": 10.0, "blur_px": 10.0}, seed=1)
    assert s["saturated"] == 1.0 and s["peak_dn"] == 255.0
    assert np.isnan(s["rmse_mm"]) and np.isnan(s["max_error_mm"])
    fine = run_case(base, spec.model_copy(update={"peak_dn": 120.0}), {"distance_m": 10.0}, 1)
    assert fine["saturated"] == 0.0 and np.isfinite(fine["rmse_mm"])
