"""The main job's frame stage on two processes, its background figures, and the tracks
table: the same numbers and bytes as one process makes, and clear failures."""

from __future__ import annotations

import csv
import functools
import os

import cv2
import numpy as np
import pytest

from twin.backend import load_mitsuba
from twin.errors import TwinError
from twin.jobs.background import Background
from twin.jobs.render_track import write_sample
from twin.jobs.track import write_tracks
from twin.render.appearance import render_appearances
from twin.render.frames import FrameRenderer
from twin.scene import load_scene
from twin.structure.simulate import simulate
from twin.tracking.centroid import LOST, SATURATED, flag_names
from twin.tracking.rois import Roi, rois_from_scene
from twin.tracking.track import collect_tracks, track
from twin.tracking.tracks import AXES, Tracks

two_cores = pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")


@pytest.fixture(scope="module")
def pair_renderer():
    """The dual-side scene's markers 4 (direct) and 13 (through both mirrors), moving."""
    sc = load_scene("dual_side_truss")
    sc = sc.model_copy(update={"markers": (sc.markers[4], sc.markers[13])})
    gt, _, _ = simulate(sc)
    apps = render_appearances(load_mitsuba("llvm_ad_mono"), sc, spp=16, seed=5)
    return sc, gt, FrameRenderer(sc, apps, seed=5)


@two_cores
def test_moments_measured_in_worker_processes_are_the_tracks_of_one_process(
    pair_renderer, tmp_path
):
    from twin.jobs.parallel_frames import parallel_moments

    sc, gt, fr = pair_renderer
    rois = rois_from_scene(sc)
    ks = range(100, 230)
    # tracked here first: this process's compiled kernel starts its threads (GNU OpenMP
    # refuses to run in a child forked after that — the workers must not need it)
    here = track(
        ((k, fr.frame_fast(gt, k)) for k in ks), rois, saturation_dn=sc.sensor.saturation_dn
    )
    got = collect_tracks(
        parallel_moments(
            fr,
            gt,
            ks,
            rois,
            threshold_dn=10.0,
            saturation_dn=sc.sensor.saturation_dn,
            workers=2,
            whole_every=50,
            on_whole=functools.partial(write_sample, tmp_path),
        ),
        rois,
    )
    assert got.frame_index.tolist() == list(ks)
    for name in ("x_px", "y_px", "diameter_px", "flags"):
        np.testing.assert_array_equal(getattr(got, name), getattr(here, name))
    assert np.ptp(got.y_px[:, 0]) > 0.1 and not got.flags.any()  # tracked, and it moves
    written = sorted(tmp_path.iterdir())  # the workers wrote the samples themselves
    assert [p.name for p in written] == [f"frame_{k:06d}.png" for k in (100, 150, 200)]
    for p in written:
        png = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        assert np.array_equal(png, fr.frame_fast(gt, int(p.stem[6:])))


def _moments(renderer, gt, frames, rois) -> list:
    """Every batch :func:`parallel_moments` gives on two workers (θ = 10 DN)."""
    from twin.jobs.parallel_frames import parallel_moments

    return list(
        parallel_moments(
            renderer,
            gt,
            frames,
            rois,
            threshold_dn=10.0,
            saturation_dn=None,
            workers=2,
            whole_every=25,
        )
    )


def test_an_roi_outside_the_frame_is_refused_before_workers_start(pair_renderer):
    _, gt, fr = pair_renderer
    bad = [Roi(4, 740, 10, 64, 64)]  # the frame is 752 wide, 2048 high
    with pytest.raises(TwinError, match="ROI of marker 4 lies outside the 752×2048 frame"):
        _moments(fr, gt, range(10), bad)
    with pytest.raises(TwinError, match="ROI of marker 7"):
        _moments(fr, gt, range(10), [Roi(7, -3, 10, 64, 64)])


def _fail(message: str) -> None:
    raise ValueError(message)


@two_cores
def test_background_work_runs_in_a_child_and_gives_back_its_answer_or_error():
    assert Background(os.getpid).result() != os.getpid()  # another process
    assert Background(os.getpid, inline=True).result() == os.getpid()
    assert Background(sum, [1, 2, 3]).result() == 6
    with pytest.raises(ValueError, match="bad plot"):
        Background(_fail, "bad plot").result()
    with pytest.raises(TwinError, match=r"_exit\) ended without an answer \(exit code 3\)"):
        Background(os._exit, 3).result()  # a crash in a native library looks like this


def _answer_in_a_daemon(queue) -> None:  # pragma: no cover - runs in the child
    queue.put(Background(os.getpid).result() == os.getpid())


def test_background_work_in_a_daemonic_process_runs_inline():
    """A daemonic process (a Dask or multiprocessing pool worker) may not start children:
    there the work runs in the process itself rather than failing."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_answer_in_a_daemon, args=(queue,), daemon=True)
    proc.start()
    assert queue.get(timeout=60) is True
    proc.join(timeout=60)
    assert proc.exitcode == 0


def _reference_csv(path, tracks, fs, d_px, d_m) -> None:
    """The table as the csv module writes it, cell by cell (what write_tracks did)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "frame", "marker", "axis", "position_px", "px", "mm", "flags"])
        for t, k in enumerate(tracks.frame_index):
            for j, mid in enumerate(tracks.marker_ids):
                for a, axis in enumerate(AXES):
                    pos = (tracks.x_px if a == 0 else tracks.y_px)[t, j]
                    w.writerow(
                        [
                            f"{k / fs:.6f}" if fs else "",
                            int(k),
                            int(mid),
                            axis,
                            f"{pos:.4f}",
                            "" if d_px is None else f"{d_px[t, j, a]:.4f}",
                            "" if d_m is None else f"{d_m[t, j, a] * 1e3:.5f}",
                            flag_names(int(tracks.flags[t, j])),
                        ]
                    )


@pytest.mark.parametrize("with_data", [True, False])
def test_tracks_csv_is_the_csv_modules_table_byte_for_byte(tmp_path, with_data):
    rng = np.random.default_rng(0)
    t, m = 7, 3
    x, y = rng.normal(50, 20, (t, m)), rng.normal(40, 20, (t, m)).astype(np.float32)
    flags = np.zeros((t, m), np.int64)
    flags[2, 1], flags[4, 0] = LOST, LOST | SATURATED
    x[2, 1] = y[2, 1] = np.nan
    tracks = Tracks(np.arange(10, 10 + t), np.array([0, 9, 13]), x, y, np.ones((t, m)), flags)
    d_px = rng.normal(0, 1, (t, m, 2)) if with_data else None
    d_m = rng.normal(0, 1e-4, (t, m, 2)).astype(np.float32) if with_data else None
    fs = 240.0 if with_data else None
    write_tracks(tmp_path / "tracks.csv", tracks, fs, d_px, d_m)
    _reference_csv(tmp_path / "ref.csv", tracks, fs, d_px, d_m)
    got = (tmp_path / "tracks.csv").read_bytes()
    assert got == (tmp_path / "ref.csv").read_bytes()
    rows = got.decode().split("\r\n")
    assert rows[1 + 2 * (2 * m + 1)].startswith(
        ("0.050000,12,9,lateral,nan,", ",12,9,lateral,nan,")
    )
    assert rows[1 + 2 * (4 * m)].endswith("lost|saturated")


class _DyingRenderer(FrameRenderer):
    """A renderer whose worker process dies at its first frame (as one killed for memory)."""

    def frame_fast(self, gt, k):
        os._exit(9)


@two_cores
def test_a_worker_that_dies_is_a_one_line_error(pair_renderer):
    from twin.jobs.parallel_frames import parallel_frames

    sc, gt, fr = pair_renderer
    dying = _DyingRenderer(sc, fr.appearances, seed=5)
    rois = rois_from_scene(sc)
    with pytest.raises(TwinError, match=r"a frame worker process died.*TWIN_FRAME_WORKERS=1"):
        _moments(dying, gt, range(60), rois)
    with pytest.raises(TwinError, match="a frame worker process died"):
        list(parallel_frames(dying, gt, range(60), rois, workers=2, whole_every=25))
