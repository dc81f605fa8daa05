"""Traffic: the generator's statistics, the side-view camera and the counting pipeline
scored against the truth, including the hard cases of §4.3.3."""

from __future__ import annotations

import itertools
import json

import cv2
import numpy as np
import pytest

from twin.data.vehicles import VEHICLE_CLASSES
from twin.scene.models import Vehicle
from twin.traffic.counting import CountingConfig, count_vehicles
from twin.traffic.generator import Direction, Pedestrian, TrafficSpec, generate_traffic
from twin.traffic.score import score_counts, true_passes
from twin.traffic.sideview import SideView, SideViewRenderer, line_crossing_times

VIEW = SideView()
SPAN = (39.0, 64.0)


def run_counter(vehicles, pedestrians=(), seconds=None, view=VIEW):
    r = SideViewRenderer(view, list(vehicles), list(pedestrians))
    n = int((seconds or r._duration()) * view.frame_rate_hz)
    rows = view.roi_rows  # the counter reads only the deck band: render just that
    frames = ((k, r.frame(k, rows)) for k in range(n))
    counted = count_vehicles(frames, CountingConfig.from_view(view))
    truth = true_passes(view, list(vehicles), SPAN, n / view.frame_rate_hz)
    return counted, truth, score_counts(counted, truth)


def entering_at(cls, direction, speed, line_u, t, lane_x):
    """A vehicle whose front crosses image column ``line_u`` at time t."""
    probe = Vehicle(
        vehicle_class=cls, speed_m_s=speed, lane_x_m=lane_x, entry_time_s=0.0, direction=direction
    )
    lane = VIEW.lane(direction)
    z = VIEW.z_of_u(line_u, lane)
    start = SPAN[0] if direction == 1 else SPAN[1]
    c = VEHICLE_CLASSES[cls]
    overhang = (c.length_m - max(c.axle_offsets_m)) / 2
    entry = t - (direction * (z - start) - overhang) / speed
    return probe.model_copy(update={"entry_time_s": entry})


def test_generator_matches_the_thesis_rates():
    spec = TrafficSpec(seed=11)
    veh, walkers = generate_traffic(spec, 39.0, 25.0)
    east = [v for v in veh if v.direction == 1]
    west = [v for v in veh if v.direction == -1]
    # Poisson counts over 35 min: 144.6 and 113.8 expected (± 3 standard deviations)
    assert abs(len(east) - 4.13 * 35) < 3 * np.sqrt(4.13 * 35)
    assert abs(len(west) - 3.25 * 35) < 3 * np.sqrt(3.25 * 35)
    speeds = np.array([v.speed_m_s for v in veh]) * 3.6
    assert 43 < speeds.mean() < 47 and speeds.min() >= 25
    for lane in (east, west):
        for a, b in itertools.pairwise(lane):
            clear = a.entry_time_s + VEHICLE_CLASSES[a.vehicle_class].length_m / a.speed_m_s
            assert b.entry_time_s >= clear + spec.min_gap_s - 1e-9
    kinds = [v.vehicle_class for v in veh]
    assert kinds.count("kei_car") > kinds.count("car") > kinds.count("light_truck")
    assert 0 < len(walkers) < 20
    again, _ = generate_traffic(spec, 39.0, 25.0)
    assert again == veh  # seeded


def test_side_view_geometry_is_the_lane_scale():
    """A vehicle's silhouette is its class length over the lane's mm/px (36.55 / 38.38)."""
    v = entering_at("three_axle_truck", -1, 11.0, 960, 3.0, 2.3)
    r = SideViewRenderer(VIEW, [v])
    img = r.radiance(3.0).copy()
    row = VIEW.lane(-1).ground_row - 20
    diff = np.abs(img[row] - r._background[row]) > 10
    cols = np.flatnonzero(diff)
    width = cols.max() - cols.min() + 1
    assert width == pytest.approx(VEHICLE_CLASSES["three_axle_truck"].length_m / 38.38e-3, abs=1)
    assert cols.max() == pytest.approx(960, abs=1)  # its front (right edge) on the line


def test_counting_a_stream_against_the_truth():
    busy = (Direction("eastbound", 1, 6.5, 10.0), Direction("westbound", -1, 2.3, 8.0))
    spec = TrafficSpec(duration_s=50.0, directions=busy, seed=3, pedestrians_per_min=2.0)
    veh, ped = generate_traffic(spec, *SPAN[:1], 25.0)
    counted, _truth, score = run_counter(veh, ped, seconds=60.0)
    for d in ("eastbound", "westbound"):
        s = score[d]
        assert s["true"] >= 4
        assert s["precision"] == 1.0 and s["recall"] == 1.0
        assert s["length_error_max_m"] < 0.1  # < 3 px at 36.55-38.38 mm/px
        # one frame (1/60 s) of a ~1.2 s line-to-line time is 0.8 % of the speed; a
        # vehicle that crosses a line while occluded is timed on its coasting track
        assert s["speed_error_mean_km_h"] < 0.3 and s["speed_error_max_km_h"] < 2.0
    assert {c.going for c in counted if c.direction == "eastbound"} == {"left"}


def test_two_vehicles_crossing_a_line_together():
    """Opposite directions cross the same line in the same frame (momentary overlap)."""
    a = entering_at("car", 1, 13.0, 960, 6.0, 6.5)
    b = entering_at("light_truck", -1, 12.0, 960, 6.0, 2.3)
    counted, truth, score = run_counter([a, b], seconds=12.0)
    assert len(truth) == 2 and len(counted) == 2
    assert score["eastbound"]["recall"] == score["westbound"]["recall"] == 1.0
    assert sorted(round(c.length_m, 1) for c in counted) == [4.5, 7.9]


def test_a_vehicle_hidden_behind_another():
    """A far-lane kei car passes its detection line wholly behind a near-lane truck: its
    track coasts through the occlusion and it is still counted, with its speed."""
    truck = entering_at("four_axle_trailer", 1, 12.5, 700, 6.0, 6.5)
    hidden = entering_at("kei_car", -1, 12.0, 760, 6.0, 2.3)
    counted, _truth, score = run_counter([truck, hidden], seconds=12.0)
    assert score["westbound"]["recall"] == 1.0 and score["westbound"]["precision"] == 1.0
    assert score["eastbound"]["recall"] == 1.0
    kei = next(c for c in counted if c.direction == "westbound")
    assert kei.speed_m_s * 3.6 == pytest.approx(12.0 * 3.6, abs=1.5)
    assert kei.length_m == pytest.approx(3.4, abs=0.15)


def test_a_pedestrian_is_not_counted():
    counted, truth, _ = run_counter([], [Pedestrian(0.0, 1.4, 1)], seconds=20.0)
    assert truth == [] and counted == []


def test_counting_a_video_file(tmp_path, cli):
    """The same pipeline on an encoded video (compression artefacts), via the CLI."""
    a = entering_at("car", 1, 13.0, 960, 5.0, 6.5)
    b = entering_at("two_axle_truck", -1, 11.0, 960, 7.0, 2.3)
    r = SideViewRenderer(VIEW, [a, b])
    path = tmp_path / "side.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 60.0, (1920, 1080), False)
    for k in range(11 * 60):
        w.write(r.frame(k, VIEW.roi_rows))
    w.release()
    cfg = tmp_path / "counting.json"

    cfg.write_text(json.dumps(CountingConfig.from_view(VIEW).to_dict()))
    out = tmp_path / "counts.csv"
    res = cli("traffic", "count", str(path), "--config", str(cfg), "--out", str(out), "--json")
    assert res.code == 0, res.err
    rows = json.loads(res.out)
    assert [r["direction"] for r in rows] == ["eastbound", "westbound"]
    assert rows[0]["length_m"] == pytest.approx(4.5, abs=0.15)
    assert rows[1]["speed_km_h"] == pytest.approx(39.6, abs=1.0)
    assert out.read_text().splitlines()[0].startswith("id,direction")
    _t1, t2 = line_crossing_times(VIEW, b, SPAN)
    assert rows[1]["time_s"] == pytest.approx(t2, abs=0.05)


def test_field_traffic_stage_joins_counts_to_displacements(tmp_path, cli):
    """The field scene's truck and car: counted from the rendered side view, joined by time
    to the (true) guardrail displacements; the run folder counts again via the CLI."""
    from twin.scene import load_scene
    from twin.structure.simulate import simulate
    from twin.traffic.field import traffic_stage

    sc = load_scene("field_girder")
    gt, _, _ = simulate(sc)
    moving = [j for j, m in enumerate(sc.markers) if not m.fiducial]
    ids = [sc.markers[j].id for j in moving]
    vertical = gt.marker_displacement_m[:, moving, 1] * 1e3
    res = traffic_stage(sc, tmp_path, gt.times_s, ids, vertical)
    rows = res["counted"]
    assert [(r["direction"], round(r["length_m"], 1)) for r in rows] == [
        ("westbound", 14.3),
        ("eastbound", 4.5),
    ]
    assert rows[0]["speed_km_h"] == pytest.approx(11.11 * 3.6, abs=0.5)
    (large,) = res["large_vehicles"]
    assert large["peak_marker"] == 4  # mid-span, as in the thesis
    # the truth of the truck alone: the same bridge simulated with the car taken out — the
    # counted event's peak and differential displacement are the truck's, whatever window
    # the event table used (the car, 6.5 m away in the far lane, adds under 2 %)
    truck = sc.load.model_copy(update={"vehicles": sc.load.vehicles[:1]})
    alone, _, _ = simulate(sc.model_copy(update={"load": truck}))
    v_alone = alone.marker_displacement_m[:, moving, 1] * 1e3
    m4, m7 = ids.index(4), ids.index(7)
    assert large["peak_mm"] == pytest.approx(v_alone[:, m4].min(), rel=0.02)
    diff = v_alone[:, m4] - v_alone[:, m7]
    assert large["differential_mm"] == pytest.approx(diff[np.abs(diff).argmax()], rel=0.03)
    on_span = 1.0 + np.array([0.0, (25.0 + 14.33) / 11.11])  # entry to exit of the truck
    assert on_span[0] < large["time_s"] < on_span[1]
    assert abs(large["peak_mm"]) < res["span_over_1000_mm"]  # 25 mm: Table 4.1 passes
    import csv

    written = list(csv.DictReader((tmp_path / "traffic.csv").open()))
    assert [float(r["length_m"]) for r in written] == pytest.approx([r["length_m"] for r in rows])
    (row,) = csv.DictReader((tmp_path / "large_vehicles.csv").open())
    assert float(row["peak_mm"]) == pytest.approx(large["peak_mm"], abs=1e-6)
    assert (tmp_path / "traffic_histograms.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "side_view.avi").read_bytes()[:4] == b"RIFF"
    r = cli("traffic", "count", str(tmp_path), "--out", str(tmp_path / "again.csv"), "--json")
    assert r.code == 0 and [x["length_m"] for x in json.loads(r.out)] == pytest.approx(
        [x["length_m"] for x in rows], abs=0.08
    )
    r = cli("traffic", "count", str(tmp_path / "side_view.avi"), "--out", str(tmp_path / "x.csv"))
    assert r.code == 2 and "--config FILE is needed" in r.err


@pytest.mark.parametrize(
    "bad",
    [
        {"duration_s": -1.0},
        {"mix": {"bus": 1.0}},
        {"seed": True},
        {"speed_mean_m_s": "12"},
        {"x": 1},
    ],
)
def test_traffic_spec_is_validated_like_a_scene(bad):
    with pytest.raises(ValueError):
        TrafficSpec(**bad)


def test_counting_config_refuses_unknown_keys_and_types(tmp_path):
    from twin.errors import TwinError
    from twin.traffic.counting import CountingConfig
    from twin.traffic.sideview import SideView

    good = CountingConfig.from_view(SideView()).to_dict()
    assert CountingConfig.from_dict(good) == CountingConfig.from_view(SideView())
    with pytest.raises(TwinError, match=r"^cfg.json: merge_pix: unknown key$"):
        CountingConfig.from_dict({**good, "merge_pix": 3}, source="cfg.json")
    with pytest.raises(TwinError, match=r"^cfg.json: min_width_px: "):
        CountingConfig.from_dict({**good, "min_width_px": "60"}, source="cfg.json")
    with pytest.raises(TwinError, match=r"^cfg.json: lanes.0.direction: "):
        lanes = [{**good["lanes"][0], "direction": 2}, good["lanes"][1]]
        CountingConfig.from_dict({**good, "lanes": lanes}, source="cfg.json")


def test_a_lost_marker_gives_no_peak_rather_than_a_smaller_one():
    """A truck's passage in which the mid-span marker is lost for most of the window: the
    event's peak is None with the marker and the count named — never the largest of the
    samples that were left (−4.42 mm reported against a true −15.04 mm before)."""
    from twin.traffic.counting import CountedVehicle
    from twin.traffic.events import vehicle_effects

    t = np.arange(0, 12, 1 / 60)
    bump = -np.exp(-(((t - 6.0) / 0.8) ** 2))
    d = np.stack([15.04 * bump, 6.0 * bump], axis=1)  # mid-span (3) and near a support (7)
    truck = CountedVehicle(1, "westbound", "left", 6.0, 5.5, 11.1, 14.3, 200.0)
    (full,) = vehicle_effects([truck], t, d, [3, 7], d[:, 0] - d[:, 1])
    assert full["peak_mm"] == pytest.approx(-15.04, abs=1e-3) and full["peak_marker"] == 3
    assert full["coverage"] == 1.0 and full["peak_reason"] is None
    lost = d.copy()
    lost[(t > 5.0) & (t < 7.5), 0] = np.nan  # lost while the truck is on the span
    (row,) = vehicle_effects([truck], t, lost, [3, 7], lost[:, 0] - lost[:, 1])
    window = int(((t >= 4.0) & (t <= 9.0)).sum())
    assert row["peak_mm"] is None and row["differential_mm"] is None
    assert row["peak_reason"] == f"marker 3 lost in 149 of {window} frames of the passage"
    assert row["differential_reason"].startswith("differential lost in 149 of")
    assert row["coverage"] == pytest.approx(1 - 149 / window, abs=1e-4)
    # one moving marker: no Eq. (4.2) pair — the differential is None with why (was 0.0)
    (one,) = vehicle_effects([truck], t, d[:, :1], [3], None)
    assert one["peak_mm"] == pytest.approx(-15.04, abs=1e-3)
    assert one["differential_mm"] is None and one["differential_reason"].startswith(
        "no differential [Eq. (4.2)]: it needs two moving markers"
    )
