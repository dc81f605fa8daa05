"""A randomised set of datasets: ``twin dataset generate SCENE --vary VARY.toml``.

Layout of DIR::

    set.json                 kind, the vary spec, the base scene's SHA-256, versions
    base_scene.toml          the scene the samples are drawn from
    samples/sample_NNNNNN/   one dataset each (its own scene.toml, truth, frames, manifest)
    index.parquet            a row per sample: its folder, seeds, draws, status, frames,
                             its manifest's SHA-256 and every drawn parameter
    manifest.json            SHA-256 and size of set.json, base_scene.toml, index.parquet
                             and each sample's manifest.json (written last)

Samples are Dask tasks (each renders its dataset in one worker process) or, with
``workers=0``, a loop here. A rerun resumes: a finished sample is confirmed from its
manifest, an interrupted one resumes inside its own dataset.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path

from twin.dataset.generate import Cluster, generate_dataset, package_versions
from twin.dataset.manifest import MANIFEST, sha256_file, stored_config
from twin.dataset.set_reader import INDEX, SET_INFO, SET_KIND
from twin.dataset.vary import VarySpec, check_fields, draw_sample, frame_range, sample_seed
from twin.errors import TwinError
from twin.fileio import atomic_text, atomic_write, output_folder
from twin.jobs.lock import claim_new_or_existing, release_folder
from twin.render.params import RenderParams
from twin.scene.io import save_scene, scene_to_toml
from twin.scene.models import Scene

Progress = Callable[[str, int, int], None]


def sample_dir(i: int) -> str:
    """The i-th sample's folder, relative to the set."""
    return f"samples/sample_{i:06d}"


def _render_seed(seq) -> int:
    return int(seq.generate_state(2)[1])


def make_sample(base: Scene, spec: VarySpec, i: int, out: str, fmt: str) -> dict:
    """Draw and render sample ``i`` (a Dask task, or a call here): its index row.

    The sample's FE model is solved with one BLAS thread wherever it runs (a Dask worker
    has one; a thread count changes the eigenvectors' last bits), so its bytes do not
    depend on which process made it."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return _make_sample(base, spec, i, out, fmt)


def _make_sample(base: Scene, spec: VarySpec, i: int, out: str, fmt: str) -> dict:
    seq = sample_seed(spec, i)
    scene, values, draws = draw_sample(base, spec, seq)
    params = RenderParams(spp=spec.spp, seed=_render_seed(seq), frames=frame_range(spec))
    row = {"sample": i, "path": sample_dir(i), "render_seed": params.seed, "draws": draws}
    row["load_seed"] = getattr(scene.load, "seed", None)
    try:
        res = generate_dataset(scene, Path(out) / sample_dir(i), params, fmt=fmt)
    except TwinError as exc:  # the record is shorter than the frames asked for, …
        return {
            **row,
            "status": "failed",
            "error": str(exc),
            "frames": 0,
            "manifest_sha256": None,
            **values,
        }
    man = Path(out) / sample_dir(i) / MANIFEST
    return {
        **row,
        "status": "ok",
        "error": None,
        "frames": res["frames_total"],
        "manifest_sha256": sha256_file(man),
        **values,
    }


def _sample_task(base: Scene, spec: VarySpec, i: int, out: str, fmt: str) -> dict:
    from twin.jobs.cluster import one_render_thread

    one_render_thread()
    return make_sample(base, spec, i, out, fmt)


def _claim(out: Path, base: Scene, spec: VarySpec, fmt: str) -> None:
    """Refuse a folder holding something else; write set.json and the base scene."""
    config = {
        # the sample count is left out: a rerun with more samples adds them (sample i's
        # seeds do not depend on how many there are)
        "vary": spec.model_dump(mode="json", exclude={"samples"}),
        "format": fmt,
        "base_scene_sha256": hashlib.sha256(scene_to_toml(base).encode()).hexdigest(),
    }
    info = out / SET_INFO
    if info.exists():
        old = stored_config(info)
        if old != config:
            raise TwinError(
                f"{out}: holds a set made with other settings: use another folder for this one"
            )
    elif out.exists() and any(out.iterdir()):
        raise TwinError(f"{out}: exists and is not a twin dataset set (no {SET_INFO})")
    out.mkdir(parents=True, exist_ok=True)
    doc = {"kind": SET_KIND, "config": config, "versions": package_versions()}
    atomic_text(info, json.dumps(doc, indent=2))
    save_scene(base, out / "base_scene.toml")


def _write_index(out: Path, rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["sample"])
    for k in {k for r in rows for k in r}:  # a number drawn as int in one sample, float in another
        vals = [r.get(k) for r in rows]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
            if any(isinstance(v, float) for v in vals):
                for r in rows:
                    r[k] = float(r[k])
    table = pa.Table.from_pylist(rows)
    atomic_write(out / INDEX, lambda tmp: pq.write_table(table, tmp))


def _write_set_manifest(out: Path, rows: list[dict]) -> dict:
    files = {}
    rels = [SET_INFO, "base_scene.toml", INDEX]
    rels += [f"{r['path']}/{MANIFEST}" for r in sorted(rows, key=lambda r: r["sample"])]
    for rel in rels:
        if (out / rel).is_file():
            files[rel] = {"sha256": sha256_file(out / rel), "bytes": (out / rel).stat().st_size}
    manifest = {"kind": SET_KIND, "files": files}
    atomic_text(out / MANIFEST, json.dumps(manifest, indent=1))
    return manifest


def _run_samples(base, spec, n, out, fmt, cluster, on_row) -> None:
    if not cluster.distributed or n == 1:
        for i in range(n):
            on_row(make_sample(base, spec, i, os.fspath(out), fmt))
        return
    from twin.dataset.batches import collect
    from twin.jobs.cluster import cluster_client

    with cluster_client(cluster.scheduler, min(cluster.workers or 1, n), "dataset sets") as client:
        base_f = client.scatter(base, broadcast=True, hash=False)
        futs = {
            client.submit(
                _sample_task, base_f, spec, i, os.fspath(out.resolve()), fmt, pure=False
            ): i
            for i in range(n)
        }
        kept = "the finished samples are kept"
        collect(futs, lambda i: f"sample {i}", lambda _i, row: on_row(row), kept)


def generate_set(
    base: Scene,
    spec: VarySpec,
    out_dir: str | os.PathLike[str],
    *,
    fmt: str = "png",
    cluster: Cluster | None = None,
    progress: Progress | None = None,
    source: str = "vary file",
) -> dict:
    """Draw ``spec.samples`` scenes from ``base`` and render each as its own dataset.

    Parameters
    ----------
    base : Scene
        The scene the fields are drawn on.
    spec : VarySpec
        The distributions, samples, frames and spp (:mod:`twin.dataset.vary`).
    out_dir : path-like
        The set's folder: empty, or a set of the same settings (resumed).
    fmt : {"png", "tiff16"}
        Frame files of every sample.
    cluster : Cluster, optional
        Dask workers (a sample per task) or, by default, this process.
    progress : callable, optional
        ``progress("samples", done, total)``.
    source : str
        The vary file, named in errors.

    Returns
    -------
    dict
        ``samples``, ``ok``, ``failed`` (sample: reason) and ``path``.
    """
    cluster = cluster or Cluster()
    out = Path(out_dir)
    check_fields(base, spec, source)
    for i in range(min(spec.samples, 3)):  # distributions that cannot give a scene: now
        draw_sample(base, spec, sample_seed(spec, i))
    cluster.check_reachable()
    output_folder(out)
    claim_new_or_existing(out)
    try:
        _claim(out, base, spec, fmt)
        (out / MANIFEST).unlink(missing_ok=True)
        rows: list[dict] = []

        def on_row(row: dict) -> None:
            rows.append(row)
            if progress:
                progress("samples", len(rows), spec.samples)

        if progress:
            progress("samples", 0, spec.samples)
        _run_samples(base, spec, spec.samples, out, fmt, cluster, on_row)
        _write_index(out, rows)
        _write_set_manifest(out, rows)
    finally:
        release_folder(out)
    failed = {r["sample"]: r["error"] for r in rows if r["status"] != "ok"}
    return {"samples": len(rows), "ok": len(rows) - len(failed), "failed": failed, "path": str(out)}
