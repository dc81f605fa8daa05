"""Where to put the markers (twin.plan.placement, twin.plan.place): Effective Independence
against an exhaustive search, the planned noise as the weight, and ``twin plan --place``
on the shipped dual-side truss."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from twin.plan.placement import auto_mac, effective_independence, fisher, metrics


def _beam_rows(n_candidates: int = 19, modes: int = 3, noise=None):
    """A simply supported beam's first modes sin(kπx/L) at evenly spaced interior
    candidates, one measured axis each, unit noise unless given."""
    x = np.arange(1, n_candidates + 1) / (n_candidates + 1)
    rows = np.stack([np.sin(k * np.pi * x) for k in range(1, modes + 1)], axis=1)
    sigma = np.ones(n_candidates) if noise is None else np.asarray(noise, float)
    return rows / sigma[:, None], np.arange(n_candidates)


def test_effective_independence_is_near_the_exhaustive_optimum():
    """4 of 19 positions for 3 modes of a simply supported beam: Effective Independence's
    det Q within 10 % of the best of all 3,876 sets (measured: it is the best), AutoMAC
    ≤ 0.3."""
    rows, owner = _beam_rows()
    chosen = effective_independence(rows, owner, 4)
    det = np.linalg.det(fisher(rows[chosen]))
    best = max(np.linalg.det(fisher(rows[list(c)])) for c in itertools.combinations(range(19), 4))
    assert det >= 0.9 * best, (det, best)
    assert metrics(rows[chosen]).max_off_automac <= 0.3
    np.testing.assert_allclose(np.diag(auto_mac(rows)), 1.0)


def test_a_noisier_position_weighs_less():
    """The same beam with the candidate EfI first keeps made 100× noisier (a far, blurred
    or hazy marker): it is no longer kept; a position the camera cannot use is never
    kept."""
    rows, owner = _beam_rows()
    first = effective_independence(rows, owner, 4)
    noise = np.ones(19)
    noise[first[0]] = 100.0
    rows2, _ = _beam_rows(noise=noise)
    assert first[0] not in effective_independence(rows2, owner, 4)
    allowed = np.ones(19, bool)
    allowed[first] = False
    assert not set(effective_independence(rows, owner, 4, allowed=allowed)) & set(first)


def test_plan_place_on_the_dual_side_truss(cli, tmp_path):
    """``twin plan dual_side_truss --place 8 --modes 6``: 34 candidate positions along the
    two lower chords, 25 usable (the rest reach the fiducials or do not move); the chosen 8
    have a larger Fisher determinant than 8 spread uniformly (measured 10^64.17 against
    10^62.72, both planner-clean), AutoMAC ≤ 0.3 (0.142), no planner
    problem; the written scene plans clean (exit 0). Bad requests: one line."""
    out = tmp_path / "placed.toml"
    res = cli("plan", "dual_side_truss", "--place", "8", "--modes", "6", "--json",
              "--write", str(out))  # fmt: skip
    assert res.code == 0, res.err
    found = json.loads(res.out)
    assert found["candidates"] == 34 and found["usable"] == 25 and len(found["nodes"]) == 8
    assert found["chosen"]["log10_det_fisher"] > found["uniform"]["log10_det_fisher"]
    assert found["chosen"]["max_off_automac"] <= 0.3 and found["problems"] == []
    assert len(found["modes_hz"]) == 6
    again = cli("plan", str(out))
    assert again.code == 0, again.err
    from twin.scene import load_scene

    ids = sorted(m.id for m in load_scene(out).markers)  # fiducials 0, 8, 9, 17 kept
    assert ids == [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 17]
    many = cli("plan", "dual_side_truss", "--place", "8", "--modes", "500")
    assert many.code == 2 and "--modes: the FE model has" in many.err
    crowd = cli("plan", "dual_side_truss", "--place", "30")
    assert crowd.code == 2 and "only 25 of 34 candidate positions are usable" in crowd.err


@pytest.mark.parametrize("bad", ["0", "-2"])
def test_place_needs_a_positive_count(cli, bad):
    res = cli("plan", "dual_side_truss", "--place", bad)
    assert res.code == 2 and "--place" in res.err


def test_modes_one_line_of_markers_cannot_tell_apart_are_named(cli):
    """The field girder's markers sit on one guardrail line: at one edge a bending and a
    torsion mode move alike (4.05 / 4.31 Hz: AutoMAC 0.96, 16.21 / 16.34 Hz: 0.98 at the
    chosen 5), which no choice of positions on that line separates: both pairs said, with
    the fix. The same span seen on both guardrails (field_girder_dual: a splitter and a
    plate mirror) tells them apart: no pair alike, AutoMAC ≤ 0.3 at the chosen 8."""
    res = cli("plan", "field_girder", "--place", "5", "--modes", "4", "--json")
    assert res.code == 0, res.err
    chosen = json.loads(res.out)["chosen"]
    assert chosen["max_off_automac"] > 0.9
    assert [pair[:2] for pair in chosen["alike"]] == [[0, 1], [2, 3]]
    text = " ".join(cli("plan", "field_girder", "--place", "5", "--modes", "4").out.split())
    assert "look alike at these markers: 4.05 and 4.31 Hz" in text
    assert "16.21 and 16.34 Hz" in text and "more lines of markers" in text
    res = cli("plan", "field_girder_dual", "--place", "8", "--modes", "4", "--json")
    assert res.code == 0, res.err
    dual = json.loads(res.out)
    assert dual["chosen"]["alike"] == [] and dual["chosen"]["max_off_automac"] <= 0.3
    assert {n.rsplit("_", 1)[0] for n in dual["nodes"]} == {"edge_left", "edge_right"}


def test_modes_named_by_kind(cli):
    """``--modes vertical:2,torsional:1``: the first two vertical and the first torsional
    FE modes are the targets (the kinds checked in the JSON's frequencies against
    ``twin modes``); a malformed or impossible request is one line."""
    res = cli("plan", "dual_side_truss", "--place", "6", "--modes", "vertical:2,torsional:1",
              "--json")  # fmt: skip
    assert res.code == 0, res.err
    chosen = json.loads(res.out)["modes_hz"]
    fe = json.loads(cli("modes", "dual_side_truss", "--count", "30", "--json").out)
    want = sorted([m["frequency_hz"] for m in fe if m["kind"] == "vertical"][:2]
                  + [m["frequency_hz"] for m in fe if m["kind"] == "torsional"][:1])  # fmt: skip
    assert chosen == pytest.approx(want, rel=1e-9)
    bad = cli("plan", "dual_side_truss", "--place", "6", "--modes", "vertical:x")
    assert bad.code == 2 and "is not KIND:COUNT" in bad.err
    many = cli("plan", "dual_side_truss", "--place", "6", "--modes", "torsional:99")
    assert many.code == 2 and "torsional modes, not 99" in many.err
