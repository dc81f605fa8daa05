"""Command-line contracts: ``twin optics dof``, ``twin optics layout``, ``twin run``."""

from __future__ import annotations

import json

import pytest

#: Table 3.2's bridge model at 40 px blur.
THESIS_DOF = (
    "optics",
    "dof",
    "--focal-length",
    "0.41",
    "--f-number",
    "32",
    "--focus-distance",
    "9.3",
    "--blur-px",
    "40",
    "--pixel-pitch",
    "5.5e-6",
)

LAYOUT_KEYS = {
    "id",
    "optical_path_m",
    "blur_px",
    "apparent_diameter_px",
    "sf_lateral_mm_per_px",
    "sf_vertical_mm_per_px",
    "in_depth_of_field",
    "overlaps",
}


def test_dof_json(cli):
    res = cli(*THESIS_DOF, "--json")
    assert res.code == 0
    data = json.loads(res.out)
    assert set(data) == {"near_m", "far_m", "depth_m"}
    assert [round(data[k], 2) for k in ("near_m", "far_m", "depth_m")] == [6.69, 15.23, 8.54]


def test_dof_beyond_hyperfocal_is_null_far_limit(cli):
    res = cli(
        "optics",
        "dof",
        "--focal-length",
        "0.05",
        "--f-number",
        "16",
        "--focus-distance",
        "30",
        "--blur-px",
        "10",
        "--pixel-pitch",
        "5e-6",
        "--json",
    )
    data = json.loads(res.out)
    assert data["far_m"] is None and data["depth_m"] is None and data["near_m"] > 0


def test_dof_exact_is_the_thin_lens_solution(cli):
    """``--exact``'s limits are where a Gaussian thin lens (1/f = 1/d + 1/v) focused at
    9.3 m spreads a point into a 40 px (0.22 mm) disk: the cone from the f/32 aperture
    towards v(d), cut by the sensor at v(D), has diameter (f/N)·|v(d) − v(D)| / v(d)."""
    args = [*THESIS_DOF, "--json"]
    approx = json.loads(cli(*args).out)
    exact = json.loads(cli(*args, "--exact").out)
    f, n, focus, blur = 0.41, 32.0, 9.3, 40 * 5.5e-6

    def v(d: float) -> float:
        return f * d / (d - f)

    for d in (exact["near_m"], exact["far_m"]):
        assert (f / n) * abs(v(d) - v(focus)) / v(d) == pytest.approx(blur, rel=1e-9)
    # Eqs. (3.2)-(3.3) write D for D - f, which widens the range on both sides
    assert exact["near_m"] > approx["near_m"] and exact["far_m"] < approx["far_m"]


@pytest.mark.parametrize(
    ("opt", "value", "reason"),
    [
        ("--f-number", "0.5", "--f-number: must be >= 1"),
        ("--focus-distance", "0.2", "--focus-distance: must exceed the focal length"),
        ("--pixel-pitch", "0", "--pixel-pitch: must be > 0"),
        ("--blur-px", "-3", "--blur-px: must be >= 0"),
    ],
)
def test_dof_bad_input(cli, opt, value, reason):
    args = {
        "--focal-length": "0.41",
        "--f-number": "32",
        "--focus-distance": "9.3",
        "--blur-px": "40",
        "--pixel-pitch": "5.5e-6",
    }
    args[opt] = value
    res = cli("optics", "dof", *[x for kv in args.items() for x in kv])
    assert res.code == 2 and reason in res.err and "Traceback" not in res.err


def test_layout_json_contract(cli):
    res = cli("optics", "layout", "dual_side_truss", "--json")
    assert res.code == 0
    rows = json.loads(res.out)
    assert len(rows) == 18
    assert all(LAYOUT_KEYS <= set(r) for r in rows)
    assert [r["id"] for r in rows] == list(range(18))
    assert all(r["in_depth_of_field"] and r["overlaps"] == [] for r in rows)


def test_layout_reports_overlaps_and_depth_of_field(cli, scene_copy):
    path = scene_copy("led_truss")
    text = path.read_text().replace("[-0.0133, 0.3, 11.05]", "[-0.0133, 0.3, 10.81]")
    path.write_text(text)
    rows = {r["id"]: r for r in json.loads(cli("optics", "layout", str(path), "--json").out)}
    assert rows[16]["overlaps"] == [15] and rows[15]["overlaps"] == [16]
    # The closest LEDs lie outside the 22-px depth of field (7.66–11.84 m).
    assert [i for i, r in rows.items() if not r["in_depth_of_field"]] == [1, 2]


def test_run_prints_the_default_layout(cli):
    res = cli("run")
    assert res.code == 0
    assert "Dual-side corner-cube truss" in res.out
    assert "18 markers; outside the depth of field: none; overlapping images: none" in res.out


def test_help_lists_commands(cli):
    res = cli("--help")
    for cmd in ("run", "optics", "scene", "backend"):
        assert cmd in res.out
