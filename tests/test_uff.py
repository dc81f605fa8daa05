"""Universal File Format out and back (twin.analysis.uff): modes and tracks round-trip
through pyuff to the file's precision, and an independent OMA tool (pyOMA2) identifies
from the written time responses the modes twin identified."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_analysis import FREQS, records, tracks_csv

from twin.analysis.identify import IdentifiedMode
from twin.analysis.uff import mode_datasets, read_uff_tracks, track_datasets, write_uff
from twin.errors import TwinError
from twin.scene.modal_file import read_modal_file


def _modes() -> list[IdentifiedMode]:
    rng = np.random.default_rng(2)
    out = []
    for f, z, d in ((3.4567891, 0.0123456, "vertical"), (12.345678, 0.0045678, "lateral")):
        shape = {str(k): {"lateral": float(rng.normal()), "vertical": float(rng.normal())}
                 for k in (3, 1, 7)}  # fmt: skip
        out.append(IdentifiedMode(f, z, d, 20, shape))
    return out


def test_modes_round_trip_to_the_files_precision(tmp_path):
    """Two modes and three markers' positions: pyuff reads back the SI units (164), the
    nodes (2411) exactly and each 55's frequency, damping ratio and shape to its six
    significant digits (the format's E13.5), lateral as X and vertical as Y; a mode seen
    only in a dual-side layout's twist channels (no translation shape) is left out."""
    import pyuff

    modes = _modes()
    geometry = {1: (0.25, -1.5, 4.0), 3: (0.25, -1.5, 12.0), 7: (-4.75, -1.5, 28.0)}
    path = write_uff(tmp_path / "modes.uff", mode_datasets(modes, geometry))
    types = [s["type"] for s in pyuff.UFF(str(path)).read_sets()]
    assert types == [164, 2411, 55, 55]
    back = read_modal_file(path)
    assert back.node_names == ("1", "3", "7")
    assert [tuple(x) for x in back.xyz_m] == [geometry[k] for k in (1, 3, 7)]
    for j, m in enumerate(modes):
        assert back.frequencies_hz[j] == pytest.approx(m.frequency_hz, rel=5e-6)
        assert back.damping_ratios[j] == pytest.approx(m.damping_ratio, rel=5e-6)
        for i, node in enumerate(back.node_names):
            want = m.shape[node]
            assert back.shapes[i, 0, j] == pytest.approx(want["lateral"], rel=5e-6, abs=1e-6)
            assert back.shapes[i, 1, j] == pytest.approx(want["vertical"], rel=5e-6, abs=1e-6)
            assert back.shapes[i, 2, j] == 0.0
    twist = IdentifiedMode(5.0, 0.01, "torsion", 10, {"1": {"torsion": 1.0}})
    assert [d["type"] for d in mode_datasets([twist, *modes], None)] == [164, 55, 55]
    alone = write_uff(tmp_path / "no_geometry.uff", mode_datasets(modes, None))
    with pytest.raises(TwinError, match="no node dataset"):
        read_modal_file(alone)  # no scene: the modes alone, not a structure


def test_tracks_round_trip_exactly_and_name_what_they_fill(tmp_path):
    """Three channels at 240 frames/s from t = 0.5 s: the ordinates come back to double
    precision, the time base to the format's six digits; a channel with 3 lost samples is
    written with them filled linearly (its ID line and a note say so), a channel with 30 %
    lost is left out (said), a torsion channel is not an image axis (left out)."""
    t = np.arange(600) / 240.0
    data = np.stack([1e-3 * np.sin(2 * np.pi * 3 * t), 2e-3 * np.cos(2 * np.pi * 5 * t),
                     1e-3 * t, t], axis=1)  # fmt: skip
    data[[10, 11, 300], 1] = np.nan
    data[:180, 2] = np.nan
    chans = [(1, "lateral"), (1, "vertical"), (2, "vertical"), (1, "torsion")]
    sets, notes = track_datasets(data, chans, 240.0, "m", start_s=0.5)
    path = write_uff(tmp_path / "tracks.uff", sets)
    back, names, fs, unit, t0 = read_uff_tracks(path)
    assert names == [(1, "lateral"), (1, "vertical")] and unit == "m" and t0 == 0.5
    assert fs == pytest.approx(240.0, rel=1e-5)
    np.testing.assert_allclose(back[:, 0], data[:, 0], rtol=1e-10, atol=1e-15)
    filled = data[:, 1].copy()
    filled[[10, 11]] = np.interp([10, 11], [9, 12], filled[[9, 12]])
    filled[300] = (filled[299] + filled[301]) / 2
    np.testing.assert_allclose(back[:, 1], filled, rtol=1e-10, atol=1e-15)
    assert notes == [
        "marker 1 vertical: 3 of 600 samples lost, filled linearly",
        "marker 2 vertical: 180 of 600 samples lost: not written",
    ]
    import pyuff

    ids = [s["id3"].strip() for s in pyuff.UFF(str(path)).read_sets() if s["type"] == 58]
    assert ids == ["complete", "3 of 600 samples lost, filled linearly"]
    dead = np.full((10, 1), np.nan)  # a channel lost in every frame: said, not a crash
    assert track_datasets(dead, [(4, "lateral")], 240.0, "m")[1] == [
        "marker 4 lateral: 10 of 10 samples lost: not written"
    ]


def test_bad_uff_files_are_one_line(tmp_path):
    """A missing file, a text file that is not UFF, a UFF without modes or time responses:
    one line naming the file."""
    with pytest.raises(TwinError, match="no such modal file"):
        read_modal_file(tmp_path / "missing.uff")
    junk = tmp_path / "junk.uff"
    junk.write_text("    -1\n    55\nthis is not a dataset\n    -1\n")
    with pytest.raises(TwinError, match=r"junk\.uff"):
        read_modal_file(junk)
    sets, _ = track_datasets(np.zeros((10, 1)) + 1.0, [(1, "lateral")], 100.0, "px")
    only_tracks = write_uff(tmp_path / "t.uff", sets)
    with pytest.raises(TwinError, match="no normal-mode dataset"):
        read_modal_file(only_tracks)
    with pytest.raises(TwinError, match="no time-response dataset"):
        read_uff_tracks(write_uff(tmp_path / "m.uff", mode_datasets(_modes(), None)))
    with pytest.raises(TwinError, match="unit 'mm' is not m or px"):
        track_datasets(np.zeros((10, 1)), [(1, "lateral")], 100.0, "mm")


def test_analyze_writes_its_credible_modes_and_pyoma2_finds_them_in_the_58(cli, tmp_path):
    """An 18-channel ambient record of three known modes (9.8, 15.6, 31.0 Hz):
    ``twin analyze --uff`` writes its credible modes (55) — read back equal to its JSON —
    and the record's time responses written as UFF 58 are read by pyuff and identified by
    pyOMA2's SSI-cov (an independent implementation): each of twin's credible modes
    within 0.5 % of pyOMA2's."""
    pytest.importorskip("pyoma2")
    from pyoma2.algorithms import SSI
    from pyoma2.setup import SingleSetup

    y, _ = records(60.0, ambient=True, seed=3)
    chans = [(j, a) for j in range(9) for a in ("lateral", "vertical")]
    path = tracks_csv(tmp_path / "tracks.csv", y, chans)
    res = cli("analyze", str(path), "--fs", "240", "--json", "--uff", str(tmp_path / "m.uff"))
    assert res.code == 0, res.err
    found = [m for m in json.loads(res.out) if m["credible"]]
    folder = cli("analyze", str(path), "--fs", "240", "--uff", str(tmp_path))
    assert folder.code == 2 and "--uff: " in folder.err and "is a folder" in folder.err
    assert len(found) >= 2
    import pyuff

    back = [s["freq"] for s in pyuff.UFF(str(tmp_path / "m.uff")).read_sets() if s["type"] == 55]
    assert back == pytest.approx([m["frequency_hz"] for m in found], rel=5e-6)
    sets, notes = track_datasets(y * 1e-3, chans, 240.0, "m")
    uff = write_uff(tmp_path / "t.uff", sets)
    import pyuff

    series = [s for s in pyuff.UFF(str(uff)).read_sets() if s["type"] == 58]
    data = np.stack([s["data"] for s in series], axis=1)
    setup = SingleSetup(data, fs=1.0 / series[0]["abscissa_inc"])
    ssi = SSI(name="SSIcov", method="cov", br=40, ordmax=60)
    setup.add_algorithms(ssi)
    setup.run_all()
    ours = [m["frequency_hz"] for m in found]
    ssi.mpe(sel_freq=ours, order_in="find_min")
    theirs = np.asarray(ssi.result.Fn, float)
    assert notes == [] and np.abs(theirs / np.array(ours) - 1).max() < 0.005, (ours, theirs)
    assert all(np.abs(FREQS / f - 1).min() < 0.01 for f in ours)  # the true modes


def test_track_writes_time_responses_in_pixels_and_refuses_without_a_rate(cli, tmp_path):
    """``twin track FRAMES --uff``: the footage's displacements in pixels (length exponent
    0, label px), one 58 per marker axis at the given frame rate; without a frame rate
    (an image folder) one line before anything is tracked or written."""
    import json as _json

    from test_tracking import _draw_dots

    centres = np.array([[50.3, 50.6], [130.7, 49.2]])
    truth = _draw_dots(tmp_path / "dots", centres, (100, 180), 16, 12, np.random.default_rng(1))
    rois = [{"marker_id": i + 1, "x0": int(cx) - 34, "y0": 8, "width": 68, "height": 84}
            for i, (cx, _) in enumerate(centres)]  # fmt: skip
    (tmp_path / "rois.json").write_text(_json.dumps(rois))
    args = ["track", str(tmp_path / "dots"), "--rois", str(tmp_path / "rois.json")]
    bad = cli(*args, "--out", str(tmp_path / "a.csv"), "--uff", str(tmp_path / "a.uff"))
    assert bad.code == 2 and "the frame rate of" in bad.err and "give --fps" in bad.err
    assert not (tmp_path / "a.csv").exists() and not (tmp_path / "a.uff").exists()
    res = cli(*args, "--out", str(tmp_path / "t.csv"), "--fps", "20", "--uff",
              str(tmp_path / "t.uff"))  # fmt: skip
    assert res.code == 0, res.err
    data, chans, fs, unit, t0 = read_uff_tracks(tmp_path / "t.uff")
    assert chans == [(1, "lateral"), (1, "vertical"), (2, "lateral"), (2, "vertical")]
    assert unit == "px" and fs == pytest.approx(20.0, rel=1e-5) and t0 == 0.0
    moved = truth[:, 0] - truth[0, 0]
    assert np.abs(data[:, 0] - moved[:, 0]).max() < 0.25  # the binarised centroid's px
    assert np.abs(data[:, 1] - moved[:, 1]).max() < 0.25
    folder = cli(*args, "--out", str(tmp_path / "u.csv"), "--uff", str(tmp_path))
    assert folder.code == 2 and "is a folder" in folder.err
