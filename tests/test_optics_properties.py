"""Property tests of the optics relations (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from twin.optics import (
    PlaneMirror,
    ScaleLookup,
    blur_diameter,
    depth_of_field,
    depth_of_field_exact,
    unfold_points,
    unfold_vectors,
    virtual_camera,
)

focal = st.floats(0.01, 1.2)
fnum = st.floats(1.0, 64.0)
ratio = st.floats(5.0, 500.0)  # focus distance / focal length
blur = st.floats(1e-7, 5e-4)
vec = st.tuples(*[st.floats(-20, 20)] * 3)
unit = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@given(focal, fnum, ratio, blur)
def test_near_le_focus_le_far(f, n, r, e):
    d = f * r
    for fn in (depth_of_field, depth_of_field_exact):
        near, far, depth = fn(f, n, d, e)
        assert 0 < near <= d <= far
        assert depth >= 0


@given(focal, fnum, ratio, blur, st.floats(1.01, 3.0))
def test_depth_grows_with_blur_and_f_number(f, n, r, e, k):
    d = f * r
    base = depth_of_field(f, n, d, e)[2]
    assume(np.isfinite(base))
    assert depth_of_field(f, n, d, e * k)[2] > base
    assert depth_of_field(f, n * k, d, e)[2] > base


@given(focal, fnum, ratio)
def test_blur_vanishes_at_focus(f, n, r):
    assert blur_diameter(f * r, f, n, f * r) == 0.0


@given(focal, fnum, ratio, blur)
def test_exact_limits_have_the_permissible_blur(f, n, r, e):
    d = f * r
    near, far, _ = depth_of_field_exact(f, n, d, e)
    np.testing.assert_allclose(blur_diameter(near, f, n, d), e, rtol=1e-9)
    if np.isfinite(far):
        np.testing.assert_allclose(blur_diameter(far, f, n, d), e, rtol=1e-6)


@given(focal, fnum, ratio, blur)
def test_depth_is_eq_3_1(f, n, r, e):
    """The depth of field against the closed form Eq. (3.1), 2εf²FD² / (f⁴ − ε²F²D²)."""
    d = f * r
    _, _, depth = depth_of_field(f, n, d, e)
    den = f**4 - e**2 * n**2 * d**2
    assume(den > 0)
    np.testing.assert_allclose(depth, 2 * e * f**2 * n * d**2 / den, rtol=1e-9)


@given(vec, unit, vec)
def test_unfolding_twice_through_one_mirror_is_identity(c, n, p):
    m = PlaneMirror("m", c, n, (1.0, 1.0))
    np.testing.assert_allclose(unfold_points(p, [m, m]), p, atol=1e-9)
    np.testing.assert_allclose(unfold_vectors(p, [m, m]), p, atol=1e-9)


@given(vec, unit, vec, unit, vec, vec)
@settings(max_examples=50)
def test_unfolding_preserves_path_length(c1, n1, c2, n2, cam, p):
    ms = [PlaneMirror("a", c1, n1, (1, 1)), PlaneMirror("b", c2, n2, (1, 1))]
    # |virtual marker − camera| equals |marker − virtual camera| (isometries).
    d1 = np.linalg.norm(unfold_points(p, ms) - np.asarray(cam))
    d2 = np.linalg.norm(np.asarray(p) - virtual_camera(cam, ms))
    np.testing.assert_allclose(d1, d2, rtol=1e-9, atol=1e-9)


@given(
    st.floats(1e-5, 1e-3),
    st.floats(1e-6, 1e-4),
    st.lists(st.floats(1, 100), min_size=2, max_size=10, unique=True),
)
def test_linear_lookup_recovers_a_line(a, b, ds):
    d = np.array(ds)
    assume(np.min(np.diff(np.sort(d))) > 1e-3)
    lut = ScaleLookup.from_points(d, a + b * d)
    np.testing.assert_allclose(lut(d), a + b * d, rtol=1e-7)
    interp = ScaleLookup.from_points(d, a + b * d, kind="interpolate")
    probe = np.array([0.5, 50.0, 150.0])
    np.testing.assert_allclose(interp(probe), a + b * probe, rtol=1e-6)
