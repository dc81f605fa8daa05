"""Model updating: fit scene parameters to identified modes (``twin calibrate``).

The parameters are member-group stiffness factors (``stiffness:GROUP``, the scene's
``structure.stiffness_factors``) or any numeric field of ``[structure]`` (added masses,
joint factors, bracing areas …), each with bounds. The residuals are, per measured mode,
the relative frequency error (f_FE − f)/f over its standard deviation and, where the mode
has a shape, (1 − MAC) over 0.02; FE modes are paired to measured ones by MAC − |Δf/f|,
each FE mode used once, and re-paired after each fit until the pairing stops changing.
:func:`scipy.optimize.least_squares` (trust-region reflective, bounds) fits them; the
parameter covariance is (JᵀJ)⁻¹ of the weighted residuals at the solution, and a parameter
whose standard deviation exceeds :data:`UNIDENTIFIABLE_FRACTION` of its value (or that
the modes do not move at all) is reported as unidentifiable, not as a number.

References
----------
.. [1] M. I. Friswell and J. E. Mottershead, Finite Element Model Updating in Structural
   Dynamics, Kluwer, 1995, ch. 7 (sensitivity-based updating, parameter variance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from twin.analysis.identify import FE_MATCH_TOLERANCE
from twin.analysis.mac import mac, pairing_score
from twin.errors import TwinError
from twin.scene.models import Scene

#: A parameter whose standard deviation exceeds this fraction of its value is not
#: identified by the modes (reported as such).
UNIDENTIFIABLE_FRACTION = 0.1
#: Relative frequency standard deviation assumed where a mode gives none, and the least
#: one believed where it does: SSI's pole spread (~0.02 %) leaves out the bias of the
#: chain before it — the twin's own rendered, tracked and identified default scene sits
#: within 0.24 % of its FE frequencies (issue 14), a 7-parameter fit trusting 0.02 % put
#: a factor 21 % off at 3 σ.
DEFAULT_FREQUENCY_STD = 0.005
MIN_FREQUENCY_STD = 0.001
#: Standard deviation of 1 − MAC (shape residual weight).
MAC_STD = 0.02
#: FE modes computed beyond the number measured (room to pair), and at most.
EXTRA_MODES = 10
MAX_MODES = 200


@dataclass(frozen=True)
class Parameter:
    """One updating parameter: ``stiffness:GROUP`` or a numeric ``[structure]`` field."""

    name: str
    lower: float
    upper: float

    @property
    def group(self) -> str | None:
        return self.name.split(":", 1)[1] if self.name.startswith("stiffness:") else None


@dataclass(frozen=True)
class MeasuredMode:
    """An identified mode: frequency, its standard deviation, shape at the markers."""

    frequency_hz: float
    frequency_std_hz: float | None = None
    shape: dict[str, dict[str, float]] | None = None  # marker id → axis → component
    #: "lateral", "vertical" or "torsional": what the mode is, where a source gives that
    #: but no shape (thesis Table 3.4); it is then paired only to FE modes of that kind.
    direction: str | None = None


def parse_parameter(text: str) -> Parameter:
    """``NAME=LOW:HIGH`` → :class:`Parameter` (one-line TwinError naming the mistake)."""
    name, sep, bounds = text.rpartition("=")
    lo, sep2, hi = bounds.partition(":")
    try:
        lower, upper = float(lo), float(hi)
    except ValueError:
        lower = upper = float("nan")
    if not sep or not sep2 or not name or not np.isfinite([lower, upper]).all():
        raise TwinError(
            f"--param: {text!r} is not NAME=LOW:HIGH (e.g. 'stiffness:diagonal=0.5:1.5')"
        )
    if not lower < upper:
        raise TwinError(f"--param {name}: the lower bound {lower:g} is not below {upper:g}")
    return Parameter(name.strip(), lower, upper)


def check_parameters(scene: Scene, params: list[Parameter]) -> None:
    """Refuse, in one line, parameters the fit cannot vary: one named twice, a field that
    is not a continuous number of ``[structure]`` (an integer such as ``panels`` is not
    fitted by least squares), bounds outside the field's own domain, a factor ≤ 0.

    Raises
    ------
    TwinError
        Naming ``--param`` and the parameter.
    """
    from pydantic import ValidationError

    from twin.scene.io import format_validation_error
    from twin.scene.structure_models import Structure

    seen: set[str] = set()
    st = scene.structure
    for p in params:
        if p.name in seen:
            raise TwinError(f"--param {p.name}: given twice")
        seen.add(p.name)
        if p.group is not None:
            if not p.lower > 0:
                raise TwinError(f"--param {p.name}: a stiffness factor is > 0 (got {p.lower:g})")
            continue
        value = getattr(st, p.name, None)
        if isinstance(value, bool | int) and not isinstance(value, float):
            raise TwinError(
                f"--param {p.name}: a whole-number field (now {value}) is not fitted as a "
                "continuous parameter: try its values one by one"
            )
        current_value(scene, p)  # a numeric field of [structure], else refused
        for bound in (p.lower, p.upper):
            try:
                Structure.model_validate({**st.model_dump(), p.name: bound})
            except ValidationError as exc:
                reason = str(format_validation_error("--param", exc)).split(": ", 1)[1]
                raise TwinError(
                    f"--param {p.name}: {bound:g} is outside its domain ({reason})"
                ) from None


def current_value(scene: Scene, p: Parameter) -> float:
    """The parameter's value in ``scene`` (a group's factor defaults to 1)."""
    st = scene.structure
    if p.group is not None:
        return float(st.stiffness_factors.get(p.group, 1.0))
    value = getattr(st, p.name, None)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TwinError(f"--param {p.name}: not a numeric field of [structure] nor stiffness:GROUP")
    return float(value)


def with_values(scene: Scene, params: list[Parameter], values: np.ndarray) -> Scene:
    """``scene`` with the parameters set to ``values``."""
    st = scene.structure
    factors = dict(st.stiffness_factors)
    fields: dict[str, float] = {}
    for p, v in zip(params, values, strict=True):
        if p.group is not None:
            factors[p.group] = float(v)
        else:
            # an integer field stays an integer (rounded); every other field is a float
            whole = isinstance(getattr(st, p.name), int)
            fields[p.name] = round(float(v)) if whole else float(v)
    new = st.model_copy(update={**fields, "stiffness_factors": factors})
    return scene.model_copy(update={"structure": new})


def fe_modes(scene: Scene, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and marker shapes (markers, 3, modes) of the scene's FE model."""
    f, shapes, _ = fe_modes_with_kinds(scene, n_modes)
    return f, shapes


def fe_modes_with_kinds(scene: Scene, n_modes: int) -> tuple[np.ndarray, np.ndarray, tuple]:
    """:func:`fe_modes` and each mode's kind (vertical, lateral, torsional, …)."""
    from twin.structure.build import build_model, scene_modes
    from twin.structure.kinematics import marker_shapes

    model = build_model(scene)
    basis = scene_modes(scene, model, n_modes=n_modes)
    return basis.frequencies_hz, marker_shapes(model, basis.shapes, scene.markers), basis.kinds


def _channels(scene: Scene, mode: MeasuredMode) -> tuple[list[tuple[int, int]], np.ndarray]:
    """(marker index, axis index) of each shape component, and the components."""
    index = {m.id: i for i, m in enumerate(scene.markers)}
    rows = [
        (index[int(mid)], a, comps[axis])
        for mid, comps in (mode.shape or {}).items()
        if int(mid) in index
        for a, axis in enumerate(("lateral", "vertical"))
        if axis in comps
    ]
    return [(i, a) for i, a, _ in rows], np.array([v for _, _, v in rows], float)


def pair_modes(
    scene: Scene,
    measured: list[MeasuredMode],
    freqs: np.ndarray,
    shapes: np.ndarray,
    kinds: tuple[str, ...] | None = None,
) -> list[int]:
    """For each measured mode the FE mode maximising MAC − |f_FE/f − 1| (frequency alone
    without a shape), each FE mode used at most once (greedy, best pairs first), none
    further than :data:`~twin.analysis.identify.FE_MATCH_TOLERANCE` in frequency (−1:
    unpaired, left out of the fit). A mode with a ``direction`` and no shape is paired
    only to FE modes of that kind (``kinds``)."""
    scores = np.full((len(measured), len(freqs)), -np.inf)
    for i, mode in enumerate(measured):
        chans, vec = _channels(scene, mode)
        for k, f in enumerate(freqs):
            if not chans and mode.direction and kinds is not None and kinds[k] != mode.direction:
                continue
            shape = mac(vec, np.array([shapes[c, a, k] for c, a in chans])) if chans else 0.0
            scores[i, k] = pairing_score(shape, f, mode.frequency_hz)
    pairs = [-1] * len(measured)
    for flat in np.argsort(-scores, axis=None):
        i, k = np.unravel_index(flat, scores.shape)
        near = abs(freqs[k] / measured[i].frequency_hz - 1) <= FE_MATCH_TOLERANCE
        if np.isfinite(scores[i, k]) and pairs[i] < 0 and k not in pairs and near:
            pairs[i] = int(k)
    return pairs


def residuals(
    scene: Scene,
    measured: list[MeasuredMode],
    freqs: np.ndarray,
    shapes: np.ndarray,
    pairs: list[int],
) -> np.ndarray:
    """Weighted residuals: (f_FE/f − 1)/σ_f per measured mode (σ_f at least
    :data:`MIN_FREQUENCY_STD`), then (1 − MAC)/0.02 per measured mode with a shape. An
    unpaired mode counts as the worst pairable one (a frequency error of
    :data:`~twin.analysis.identify.FE_MATCH_TOLERANCE`, MAC 0): a fit never lowers its
    cost by pushing a mode out of reach."""
    out = []
    for mode, k in zip(measured, pairs, strict=True):
        sigma = (mode.frequency_std_hz or 0.0) / mode.frequency_hz or DEFAULT_FREQUENCY_STD
        err = freqs[k] / mode.frequency_hz - 1 if k >= 0 else FE_MATCH_TOLERANCE
        out.append(err / max(sigma, MIN_FREQUENCY_STD))
    for mode, k in zip(measured, pairs, strict=True):
        chans, vec = _channels(scene, mode)
        if chans:
            fe = np.array([shapes[c, a, k] for c, a in chans]) if k >= 0 else None
            out.append((1 - (mac(vec, fe) if fe is not None else 0.0)) / MAC_STD)
    return np.array(out)


@dataclass(frozen=True)
class Calibration:
    """The fit: parameters before/after, their standard deviations, the paired modes."""

    params: list[Parameter]
    start: np.ndarray
    values: np.ndarray  # fitted where identifiable, else the start value
    std: np.ndarray  # NaN where the modes do not move the parameter
    identifiable: np.ndarray  # bool
    measured: list[MeasuredMode]
    before_hz: np.ndarray  # paired FE frequency per measured mode, start and end
    after_hz: np.ndarray
    mac_before: np.ndarray  # NaN without a shape
    mac_after: np.ndarray
    cost: tuple[float, float]  # ½Σr² at start and end
    scene: Scene
    at_bound: np.ndarray  # −1 held at the lower bound, +1 at the upper, 0 inside
    scene_values: np.ndarray  # the parameters in the scene before (the start is clipped)
    scenes: tuple[Scene, ...] = ()  # every case's updated scene (calibrate_cases)
    fitted: np.ndarray | None = None  # where the fit ended, identifiable or not


def _paired(scene, measured, freqs, shapes, pairs):
    f = np.array([freqs[k] if k >= 0 else np.nan for k in pairs])
    macs = []
    for mode, k in zip(measured, pairs, strict=True):
        chans, vec = _channels(scene, mode)
        ok = chans and k >= 0
        macs.append(mac(vec, np.array([shapes[c, a, k] for c, a in chans])) if ok else np.nan)
    return f, np.array(macs)


def _all_residuals(states, cases, pairs) -> np.ndarray:
    """The residuals of every case, one after the other."""
    return np.concatenate(
        [
            residuals(sc, measured, f, s, p)
            for (sc, f, s, _), (_, measured), p in zip(states, cases, pairs, strict=True)
        ]
    )


def _all_pairs(states, cases) -> list[list[int]]:
    return [
        pair_modes(sc, measured, f, s, kinds)
        for (sc, f, s, kinds), (_, measured) in zip(states, cases, strict=True)
    ]


def _residual_fn(model_at, cases, pairs: list[list[int]] | None = None):
    """The residuals as a function of the parameters mapped to [0, 1]: with ``pairs``
    for that pairing, without it re-paired at every evaluation (mode tracking: an FE
    mode overtaking another is followed by what it is, not by its index)."""

    def fun(v: np.ndarray) -> np.ndarray:
        states = model_at(v)
        return _all_residuals(states, cases, pairs or _all_pairs(states, cases))

    return fun


def _fit(model_at, cases, u: np.ndarray, pairs: list[list[int]], rounds: int):
    """Least squares from ``u`` (parameters mapped to [0, 1]) with the modes re-paired
    at every evaluation, restarted (at most ``rounds`` times) while the pairing at the
    solution differs from the one it started from; the last fit and its pairing."""
    for _ in range(rounds):
        fit = least_squares(
            _residual_fn(model_at, cases), u, bounds=(0.0, 1.0), diff_step=1e-4, x_scale="jac"
        )
        u = fit.x
        new_pairs = _all_pairs(model_at(u), cases)
        if new_pairs == pairs:
            break
        pairs = new_pairs
    return fit, pairs


def _jacobian(fun, u: np.ndarray, step: float = 1e-4) -> np.ndarray:
    """d residuals / d u by one-sided differences pointing into [0, 1] (the trust-region
    solver's own ``jac`` is zeroed for a parameter held at a bound)."""
    r0 = fun(u)
    cols = []
    for j in range(len(u)):
        h = step if u[j] + step <= 1.0 else -step
        v = u.copy()
        v[j] += h
        cols.append((fun(v) - r0) / h)
    return np.stack(cols, axis=1)


def _parameter_std(jac_u: np.ndarray, fun_value: np.ndarray, span: np.ndarray):
    """Standard deviation of each parameter, (JᵀJ)⁻¹ of the weighted residuals at the
    solution, and whether the modes move it at all (NaN std where not)."""
    jac = jac_u / span  # d r / d value
    std = np.full(jac.shape[1], np.nan)
    moved = np.linalg.norm(jac, axis=0) > 1e-9 * max(1.0, float(np.abs(fun_value).max()))
    if moved.any():
        # (JᵀJ)⁻¹ by SVD, a near-null direction (parameters the modes move only together)
        # giving a huge variance rather than being dropped as a pseudo-inverse would
        _, sv, vt = np.linalg.svd(jac[:, moved], full_matrices=False)
        cov = vt.T @ np.diag(1.0 / np.maximum(sv, 1e-150) ** 2) @ vt
        std[moved] = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return std, moved


def calibrate(
    scene: Scene, measured: list[MeasuredMode], params: list[Parameter], rounds: int = 3
) -> Calibration:
    """Fit ``params`` of ``scene`` to ``measured`` modes (see the module's description).

    Parameters
    ----------
    scene : Scene
        The model to update (its structure; markers give the shape channels).
    measured : list of MeasuredMode
        Identified modes.
    params : list of Parameter
        What to fit, with bounds.
    rounds : int
        Fit–re-pair rounds at most.

    Returns
    -------
    Calibration
    """
    return calibrate_cases([(scene, measured)], params, rounds)


def _model_at(cases, params: list[Parameter], lo, span, n_modes: list[int]):
    def model_at(u: np.ndarray):
        out = []
        for (scene, _), n in zip(cases, n_modes, strict=True):
            sc = with_values(scene, params, lo + u * span)
            out.append((sc, *fe_modes_with_kinds(sc, n)))
        return out

    return model_at


def _enough_modes(cases, params, lo, span, u) -> list[int]:
    """FE modes to compute per case: enough to pair its highest measured mode."""
    n_modes = []
    for case in cases:
        n = len(case[1]) + EXTRA_MODES
        top = max(m.frequency_hz for m in case[1]) * (1 + FE_MATCH_TOLERANCE)
        while _model_at([case], params, lo, span, [n])(u)[0][1].max() < top and n < MAX_MODES:
            n = min(2 * n, MAX_MODES)
        n_modes.append(n)
    return n_modes


def _concat_paired(states, cases, pairs) -> tuple[np.ndarray, np.ndarray]:
    parts = [
        _paired(sc, measured, f, s, p)
        for (sc, f, s, _), (_, measured), p in zip(states, cases, pairs, strict=True)
    ]
    return np.concatenate([a for a, _ in parts]), np.concatenate([b for _, b in parts])


def calibrate_cases(
    cases: list[tuple[Scene, list[MeasuredMode]]], params: list[Parameter], rounds: int = 3
) -> Calibration:
    """One set of ``params`` fitted to several scenes' measured modes at once.

    Each case is a scene (e.g. the truss with 8, 6, 4 or 2 deck plates) and the modes
    measured on it; the parameters are shared, the residuals of all cases stacked. The
    result's ``scene`` is the first case's updated scene, ``scenes`` all of them, and
    ``measured``/``before_hz``/``after_hz`` run over the cases in order.
    """
    if not cases or any(not measured for _, measured in cases):
        raise TwinError("--modes: no measured mode to calibrate against")
    scene = cases[0][0]
    lo = np.array([p.lower for p in params])
    hi = np.array([p.upper for p in params])
    scene_values = np.array([current_value(scene, p) for p in params])
    x0 = np.clip(scene_values, lo, hi)
    span = hi - lo
    u = (x0 - lo) / span
    model_at = _model_at(cases, params, lo, span, _enough_modes(cases, params, lo, span, u))
    states0 = model_at(u)
    pairs = _all_pairs(states0, cases)
    if max(max(p) for p in pairs) < 0:
        raise TwinError("--modes: no measured mode lies within 25 % of an FE mode")
    start_cost = 0.5 * float(np.sum(_all_residuals(states0, cases, pairs) ** 2))
    fit, pairs = _fit(model_at, cases, u, pairs, rounds)
    values = lo + fit.x * span
    jac = _jacobian(_residual_fn(model_at, cases, pairs), fit.x)
    std, moved = _parameter_std(jac, fit.fun, span)
    rel = std / np.maximum(np.abs(values), 1e-12)
    # a value held at a bound is where the bounds stopped it, not what the modes say
    at_bound = np.where(fit.x <= 1e-6, -1, np.where(fit.x >= 1 - 1e-6, 1, 0))
    identifiable = moved & (rel <= UNIDENTIFIABLE_FRACTION) & (at_bound == 0)
    fitted = values
    # what is not identified is not guessed: the written model keeps its start value
    values = np.where(identifiable, values, x0)
    states = model_at((values - lo) / span)
    before, mac_b = _concat_paired(states0, cases, _all_pairs(states0, cases))
    pairs = _all_pairs(states, cases)
    after, mac_a = _concat_paired(states, cases, pairs)
    return Calibration(
        params,
        x0,
        values,
        std,
        identifiable,
        [m for _, measured in cases for m in measured],
        before,
        after,
        mac_b,
        mac_a,
        (start_cost, 0.5 * float(np.sum(_all_residuals(states, cases, pairs) ** 2))),
        states[0][0],
        at_bound,
        scene_values,
        tuple(st[0] for st in states),
        fitted,
    )
