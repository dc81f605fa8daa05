"""Datasets on Dask (the same bytes as a serial run, a worker killed mid-run) and
randomised sets of datasets (seeds, index, verify, lazy streaming)."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import twin.dataset as td
from twin.dataset.generate import Cluster, generate_dataset
from twin.dataset.manifest import JOURNAL
from twin.dataset.sample_set import generate_set, make_sample
from twin.dataset.vary import VarySpec, draw_sample, load_vary, sample_seed
from twin.errors import TwinError
from twin.render.params import RenderParams
from twin.scene import load_scene

DATA = Path(__file__).parent / "data"
SCENE = DATA / "dataset_v1_scene.toml"
PARAMS = RenderParams(frames="118:130", spp=16)

VARY = """
seed = 11
samples = 3
frames = 4
spp = 8
[fields]
"lens.f_number" = { uniform = [16.0, 32.0] }
"sensor.read_noise_e" = { loguniform = [2.0, 20.0] }
"markers.kind" = { choice = ["corner_cube", "led"] }
camera_distance_m = { uniform = [8.5, 10.5] }
blur_px = { uniform = [0.0, 20.0] }
"""


@pytest.fixture(scope="module")
def scene():
    return load_scene(SCENE)


@pytest.fixture(scope="module")
def serial(tmp_path_factory, scene):
    out = tmp_path_factory.mktemp("serial") / "ds"
    generate_dataset(scene, out, PARAMS, zarr=True, chunk=4)
    return json.loads((out / "manifest.json").read_text())


def test_two_workers_write_the_serial_bytes(tmp_path, scene, serial):
    """Three batches on a local cluster of two processes: every file (frames, Zarr
    chunks, truth) has the serial run's SHA-256."""
    out = tmp_path / "ds"
    res = generate_dataset(scene, out, PARAMS, zarr=True, chunk=4, cluster=Cluster(workers=2))
    assert res["status"] == "written" and res["frames"] == 12
    assert json.loads((out / "manifest.json").read_text()) == serial
    assert td.verify(out).ok


def test_a_killed_worker_leaves_the_manifest_unchanged(tmp_path, scene):
    """SIGKILL one of two workers (its nanny restarts it) while batches render: the
    generation completes, with the manifest of an uninterrupted serial run."""
    from twin.jobs.cluster import close_client, local_cluster

    params = RenderParams(frames="0:144", spp=8)
    ref = tmp_path / "ref"
    generate_dataset(scene, ref, params, chunk=2)
    client, cluster = local_cluster(2)
    out, result, killed = tmp_path / "ds", {}, []
    try:

        def run() -> None:
            result["res"] = generate_dataset(
                scene, out, params, chunk=2, cluster=Cluster(scheduler=cluster.scheduler_address)
            )

        worker = threading.Thread(target=run)
        worker.start()
        journal = out / JOURNAL
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and worker.is_alive():
            if journal.is_file() and len(journal.read_text().splitlines()) >= 6:
                pid = next(iter(cluster.workers.values())).process.pid
                os.kill(pid, signal.SIGKILL)
                killed.append(len(journal.read_text().splitlines()))
                break
            time.sleep(0.01)
        worker.join(120)
    finally:
        close_client(client, cluster)
    assert killed and killed[0] < 144, "the worker was killed after the run had finished"
    assert result["res"]["frames_total"] == 144
    ref_manifest = json.loads((ref / "manifest.json").read_text())
    assert json.loads((out / "manifest.json").read_text()) == ref_manifest


def test_cluster_refusals(tmp_path, scene):
    with pytest.raises(TwinError, match="--workers: must be >= 0"):
        Cluster(workers=-1)
    with pytest.raises(TwinError, match="--scheduler: cannot reach"):
        generate_dataset(
            scene, tmp_path / "x", PARAMS, chunk=4, cluster=Cluster(scheduler="tcp://127.0.0.1:9")
        )
    assert not (tmp_path / "x").exists()  # refused before anything was written


@pytest.fixture(scope="module")
def vary_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("vary") / "vary.toml"
    p.write_text(VARY)
    return p


@pytest.fixture(scope="module")
def sample_set(tmp_path_factory, vary_file, scene):
    out = tmp_path_factory.mktemp("set") / "set"
    res = generate_set(scene, load_vary(vary_file), out)
    assert res == {"samples": 3, "ok": 3, "failed": {}, "path": str(out)}
    return out


def test_the_draws_follow_the_seed_sequence(vary_file, scene):
    """Sample i's values are drawn, in the file's order, from SeedSequence(seed).spawn()[i];
    its camera lies on the base's line of sight at the drawn distance, and its focus gives
    the drawn blur at the aim point [Eq. (3.4)]."""
    from twin.optics.dof import blur_diameter

    spec = load_vary(vary_file)
    seq = np.random.SeedSequence(11).spawn(3)[2]
    sc, values, draws = draw_sample(scene, spec, seq)
    rng = np.random.default_rng(np.random.SeedSequence(11).spawn(3)[2])
    f_number = rng.uniform(16.0, 32.0)
    assert draws == 1 and values["lens.f_number"] == f_number == sc.lens.f_number
    aim = np.asarray(scene.camera.look_at_m)
    eye = np.asarray(sc.camera.position_m)
    assert np.linalg.norm(aim - eye) == pytest.approx(values["camera_distance_m"], rel=1e-12)
    base_dir = aim - np.asarray(scene.camera.position_m)
    cos = np.dot(aim - eye, base_dir) / np.linalg.norm(aim - eye) / np.linalg.norm(base_dir)
    assert cos == pytest.approx(1.0, abs=1e-12)
    blur_m = blur_diameter(
        values["camera_distance_m"], sc.lens.focal_length_m, f_number, sc.lens.focus_distance_m
    )
    assert blur_m / sc.sensor.pixel_pitch_m == pytest.approx(values["blur_px"], rel=1e-6)
    assert {m.kind for m in sc.markers} == {values["markers.kind"]}
    assert sc.load.seed == int(seq.generate_state(1)[0])
    assert sample_seed(spec, 2).spawn_key == (2,)
    np.testing.assert_array_equal(sample_seed(spec, 2).generate_state(4), seq.generate_state(4))


def test_set_index_verify_and_reproduction(sample_set, vary_file, scene, tmp_path):
    idx = pq.read_table(sample_set / "index.parquet").to_pandas()
    assert list(idx["sample"]) == [0, 1, 2] and set(idx["status"]) == {"ok"}
    for k in ("lens.f_number", "sensor.read_noise_e", "markers.kind", "blur_px"):
        assert idx[k].notna().all()
    assert idx["render_seed"].nunique() == 3 and (idx["frames"] == 4).all()
    rep = td.verify_set(sample_set)
    assert rep.ok and rep.checked > 3 * 10
    # sample 1 made alone, in another folder: the bytes the index names
    row = make_sample(scene, load_vary(vary_file), 1, str(tmp_path), "png")
    assert row["manifest_sha256"] == idx["manifest_sha256"][1]
    # a frame damaged: verify names it under its sample
    frame = next((sample_set / "samples/sample_000002/frames").glob("*.png"))
    data = frame.read_bytes()
    frame.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))
    try:
        rep = td.verify_set(sample_set)
        assert rep.corrupt == [f"samples/sample_000002/frames/{frame.name}"]
    finally:
        frame.write_bytes(data)


def test_set_on_two_workers_is_the_serial_set(sample_set, vary_file, scene, tmp_path):
    out = tmp_path / "set"
    generate_set(scene, load_vary(vary_file), out, cluster=Cluster(workers=2))
    for name in ("manifest.json", "index.parquet"):
        assert (out / name).read_bytes() == (sample_set / name).read_bytes()


def test_the_set_streams_lazily(sample_set):
    """open_set(...).stream(): parameters as drawn, frames as dask arrays read only when
    computed (equal to the PNG files), truth per frame."""
    import cv2
    import dask.array as da

    st = td.open_set(sample_set)
    assert len(st) == 3 and st.complete
    seen = 0
    for i, (params, frames, truth) in enumerate(st.stream()):
        assert isinstance(frames, da.Array) and frames.shape[0] == truth.sizes["frame"] == 4
        assert params["lens.f_number"] == st.index["lens.f_number"][i]
        png = cv2.imread(str(st[i].root / "frames/frame_000002.png"), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(frames[2].compute(), png)
        seen += 1
    assert seen == 3


def test_vary_refusals(tmp_path, scene, cli):
    bad = tmp_path / "bad.toml"
    bad.write_text('[fields]\n"lens.f_nuber" = { uniform = [1, 2] }\n')
    with pytest.raises(TwinError, match=r"fields\.lens\.f_nuber: not a field of the scene"):
        generate_set(scene, load_vary(bad), tmp_path / "o", source=str(bad))
    bad.write_text('[fields]\n"lens.f_number" = { uniform = [3, 2] }\n')
    with pytest.raises(TwinError, match=r"bad\.toml: fields\.lens\.f_number: .*lo <= hi"):
        load_vary(bad)
    bad.write_text('[fields]\n"lens.f_number" = { uniform = [1, 2], choice = [3] }\n')
    with pytest.raises(TwinError, match="exactly one of"):
        load_vary(bad)
    # a lens that can never frame the markers: every draw refused, said with the reason
    spec = VarySpec(fields={"lens.focal_length_m": {"uniform": [-2.0, -1.0]}})
    with pytest.raises(TwinError, match="20 draws all gave scenes the model refuses"):
        generate_set(scene, spec, tmp_path / "o2")
    assert not (tmp_path / "o2").exists()
    good = tmp_path / "vary.toml"
    good.write_text(VARY)
    args = ("dataset", "generate", str(SCENE), "--vary", str(good), "--out", str(tmp_path))
    r = cli(*args, "--spp", "4")
    assert r.code != 0 and "--spp: not used with --vary" in r.err
    r = cli("dataset", "generate", str(SCENE), "--samples", "3", "--out", str(tmp_path / "d"))
    assert r.code != 0 and "--samples: only with --vary" in r.err


def test_a_failing_batch_is_one_line(tmp_path):
    """A task that raises on the worker (here: no renderer) ends the generation with one
    line naming the batch and its frames, not a traceback."""
    from twin.dataset.batches import render_on_dask
    from twin.jobs.cluster import close_client, local_cluster

    client, cluster = local_cluster(1)
    try:
        with pytest.raises(TwinError, match=r"batch 0 \(frames 0–3\) failed on the cluster: "):
            render_on_dask(
                client, tmp_path, "png", [range(4)], [0], 4, False, None, None, PARAMS,
                lambda entries, n: None,
            )  # fmt: skip
    finally:
        close_client(client, cluster)


class _Future:
    """What collect reads of a Dask future."""

    def __init__(self, status: str, result=None):
        self.status, self._result, self.cancelled = status, result, False

    def result(self):
        return self._result

    def exception(self):
        return None

    def cancel(self):
        self.cancelled = True


def test_a_lost_scheduler_or_task_is_one_line():
    """Datasets and sets collect their tasks alike: a scheduler that goes away mid-run is
    one line saying what is kept for the rerun (a set raised Dask's comm error before); a
    task that did not finish cancels the rest and names itself."""
    from twin.dataset.batches import collect

    done = []
    a, b = _Future("finished", "row 0"), _Future("finished", "row 1")

    def dying(futures):
        yield a
        raise OSError("Timed out trying to connect to tcp://10.0.0.9:8786 after 30 s")

    kept = "the finished samples are kept"
    with pytest.raises(TwinError) as exc:
        collect({a: 0, b: 1}, "sample {}".format, lambda *kr: done.append(kr), kept,
                completed=dying)  # fmt: skip
    assert str(exc.value) == (
        "lost the Dask cluster (OSError: Timed out trying to connect to tcp://10.0.0.9:8786 "
        "after 30 s); the finished samples are kept: rerun to resume"
    )
    assert done == [(0, "row 0")]
    c, d = _Future("cancelled"), _Future("pending")
    with pytest.raises(TwinError) as exc:
        collect({c: 3, d: 4}, "sample {}".format, lambda *kr: None, kept, completed=iter)
    assert (
        str(exc.value) == "sample 3 failed on the cluster: the task was cancelled; rerun to resume"
    )
    assert d.cancelled
