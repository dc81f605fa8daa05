"""The FE core against closed-form beam solutions."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from twin.structure.loads import half_sine_pulse, moving_load_modal_force, nodal_modal_force
from twin.structure.model import FEModel
from twin.structure.modes import modal_analysis, rayleigh_coefficients, rayleigh_ratios
from twin.structure.response import modal_response, newmark, static_displacement
from twin.structure.sections import STEEL, rectangle

L = 10.0
SEC = rectangle(0.2, 0.4)
EI = STEEL.youngs_modulus_pa * SEC.iz_m4
MU = STEEL.density_kg_m3 * SEC.area_m2


def beam(n: int = 40, *, ends: str = "simple", lumped: bool = False, section=SEC) -> FEModel:
    m = FEModel(lumped=lumped)
    for i in range(n + 1):
        m.add_node((0.0, 0.0, L * i / n), f"beam_{i}")
    for i in range(n):
        m.add_member(i, i + 1, section, STEEL)
    if ends == "simple":
        m.support(0, (True, True, True, False, False, True))
        m.support(n, "roller")
    else:
        m.support(0, "fixed")
    return m


def vertical_frequencies(basis, count=4):
    return [f for f, k in zip(basis.frequencies_hz, basis.kinds, strict=True) if k == "vertical"][
        :count
    ]


@pytest.mark.parametrize("lumped", [False, True])
def test_simply_supported_frequencies(lumped):
    basis = modal_analysis(beam(lumped=lumped), 16)
    exact = [(k * np.pi) ** 2 / (2 * np.pi * L**2) * np.sqrt(EI / MU) for k in range(1, 5)]
    np.testing.assert_allclose(vertical_frequencies(basis), exact, rtol=5e-3)


def test_cantilever_frequencies():
    basis = modal_analysis(beam(ends="cantilever"), 16)
    beta_l = np.array([1.875104069, 4.694091133, 7.854757438, 10.99554073])
    exact = beta_l**2 / (2 * np.pi * L**2) * np.sqrt(EI / MU)
    np.testing.assert_allclose(vertical_frequencies(basis), exact, rtol=5e-3)


def test_mass_normalisation_and_kinds():
    model = beam()
    basis = modal_analysis(model, 8)
    _, m_mat = model.assemble()
    gram = basis.shapes.T @ (m_mat @ basis.shapes)
    np.testing.assert_allclose(gram, np.eye(8), atol=1e-9)
    assert basis.kinds[:2] == ("lateral", "vertical")  # weak axis first (width 0.2 < 0.4)


def test_static_midspan_deflection():
    model = beam(n=20)
    f = np.zeros(model.n_dof)
    p = 10e3
    f[6 * 10 + 1] = -p
    u = static_displacement(model, f)
    assert u[6 * 10 + 1] == pytest.approx(-p * L**3 / (48 * EI), rel=1e-3)


def test_timoshenko_softens_a_deep_beam():
    deep = rectangle(1.0, 1.5)
    eb = modal_analysis(beam(section=deep), 24)
    model = beam(section=deep)
    model.timoshenko = True
    tim = modal_analysis(model, 24)
    f_eb, f_tim = vertical_frequencies(eb, 2), vertical_frequencies(tim, 2)
    assert f_tim[0] < f_eb[0] and f_tim[1] / f_eb[1] < f_tim[0] / f_eb[0] < 1.0


def test_moving_force_matches_series_solution():
    """A constant force crossing a simply supported beam (undamped, Frýba's series)."""
    model = beam(n=40)
    basis = modal_analysis(model, 30)
    vert = [i for i, k in enumerate(basis.kinds) if k == "vertical"]
    shapes = basis.shapes[:, vert]
    omega = basis.omega[vert]
    c, p = 20.0, 50e3
    dt = 1e-3
    t = np.arange(0, L / c, dt)
    line = [(0.0, np.arange(41))]
    force = moving_load_modal_force(model, shapes, line, (c * t)[:, None], np.array([p]), 0.0)
    q, _ = modal_response(omega, np.zeros_like(omega), force, dt)
    w_mid = q @ shapes[6 * 20 + 1]
    n = np.arange(1, 40)
    wn = (n * np.pi / L) ** 2 * np.sqrt(EI / MU)
    big = n * np.pi * c / L
    series = (2 * p / (MU * L)) * np.sum(
        np.sin(n * np.pi / 2)[None]
        / (wn**2 - big**2)[None]
        * (np.sin(big[None] * t[:, None]) - big / wn * np.sin(wn[None] * t[:, None])),
        axis=1,
    )
    np.testing.assert_allclose(w_mid, -series, atol=2e-3 * np.abs(series).max())


def test_modal_superposition_matches_newmark():
    model = beam(n=20)
    basis = modal_analysis(model, 60)
    alpha, beta = rayleigh_coefficients(basis.frequencies_hz[0], 0.02, 60.0, 0.02)
    zeta = rayleigh_ratios(basis.frequencies_hz, alpha, beta)
    dt = 2e-4
    t = np.arange(0, 0.6, dt)
    pulse = 5e3 * half_sine_pulse(t, 0.01, 0.01)
    node = 7
    p = nodal_modal_force(basis.shapes, [node], np.array([0.0, -1.0, 0.0]), pulse)
    q, _ = modal_response(basis.omega, zeta, p, dt)
    u_modal = q @ basis.shapes[6 * node + 1]
    k_mat, m_mat = model.assemble()
    free = model.free_dofs(k_mat)
    kf, mf = k_mat[free][:, free], m_mat[free][:, free]
    cf = alpha * mf + beta * kf
    f_full = np.zeros((len(t), model.n_dof))
    f_full[:, 6 * node + 1] = -pulse
    u_nm = newmark(kf, mf, sp.csr_matrix(cf), f_full[:, free], dt)
    col = int(np.flatnonzero(free == 6 * node + 1)[0])
    np.testing.assert_allclose(u_modal, u_nm[:, col], atol=1e-2 * np.abs(u_nm[:, col]).max())
