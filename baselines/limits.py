"""What a controller can achieve against the configured disturbance: floors
from the linear model of docs/physics.md §4, augmented with constant and
orbit-rate disturbance states, for any
:class:`~sat_attitude_env.config.SatelliteConfig`: :func:`perfect_yaw_floor`
(the paper's loop, every state measured), :func:`unobservable_modes` (what
roll, pitch and the wheel momenta cannot see) and :func:`yaw_blind_floor`
(the best any yaw-blind LTI controller can guarantee).  With sensor
biases (:func:`biased_model`): :func:`bias_modes` (which biases the sensors
cannot tell from an attitude offset), :func:`bias_floor` (the floor for
given biases) and :func:`bias_draw_floor` (its mean and worst case over a
uniform per-episode draw).  With a failed transverse wheel and no coils:
:func:`failed_wheel_floor`.  The models and the arguments are in
docs/limits.md.  ``sat-attitude limits`` prints :func:`limits`
(:func:`add_parser`); ``--bias`` / ``--bias-draw`` print the bias floors,
``--failed-wheel`` the failed-wheel ones, and ``--sensing-bound`` or
``--fragility`` what the coils can do as a yaw sensor
(:mod:`baselines.active_sensing`).
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from dataclasses import dataclass

import numpy as np

from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.linear import linear_model
from sat_attitude_env.validation import output_file

from .gains import Gains, check_config, paper_gains

__all__ = ["AugmentedModel", "UnobservableMode", "augmented_model", "disturbance_coefficients",
           "perfect_yaw_floor", "decoupled_loop_floor", "unobservable_modes", "yaw_blind_floor",
           "BIAS_NAMES", "BiasMode", "biased_model", "bias_modes", "bias_floor", "bias_draw_floor",
           "FAILABLE_WHEELS", "failed_wheel_floor", "failed_wheel_limits",
           "limits", "parse_overrides", "add_parser", "run"]

_AXES = ("yaw", "roll", "pitch")
#: Indices in the augmented state: plant 0-5, wheel momenta 6-8, then
#: (constant, oscillator p, oscillator q) for yaw, roll, pitch.
_N_PLANT, _N_WHEEL = 6, 3
_DIST0 = _N_PLANT + _N_WHEEL
#: Relative singular-value threshold of the PBH test.  For the paper's
#: satellite the unobservable directions give ~1e-16 of the largest singular
#: value and the smallest observable one ~4e-4: the threshold sits far from both.
_PBH_RTOL = 1e-9


@dataclass(frozen=True)
class AugmentedModel:
    """``z_dot = a z``, ``y = c z`` (docs/limits.md), with labels.

    ``a`` (n, n) in 1/s, ``c`` (5, n), n = 18 (:func:`augmented_model`) or
    23 / 20 (:func:`biased_model`); ``state_names`` and ``output_names``
    label the rows and columns.
    """

    a: np.ndarray
    c: np.ndarray
    state_names: tuple
    output_names: tuple
    orbit_rate: float


@dataclass(frozen=True)
class UnobservableMode:
    """One real unobservable direction of the augmented model.

    Attributes:
        frequency: rad/s (0 for a constant torque).
        phase: ``"constant"``, ``"cos"`` or ``"sin"``: the yaw motion it
            causes is ``psi1 = yaw_amplitude * (1, cos(Omega t),
            sin(Omega t))``.
        torque: ``(a0, a1, a2)``, each a triple (yaw, roll, pitch), the
            disturbance coefficients of the mode, scaled so that the largest
            is 1 (N m per unit).
        attitude_amplitude: amplitude of (yaw, roll, pitch) per unit of
            ``torque``, rad.
    """

    frequency: float
    phase: str
    torque: tuple
    attitude_amplitude: tuple

    def description(self) -> str:
        parts = []
        for name, vector in zip(("a0", "a1", "a2"), self.torque):
            for axis, v in zip(_AXES, vector):
                if v != 0.0:
                    parts.append(f"{name}_{axis} = {v:+.4g}")
        axes = sorted({axis for vector in self.torque for axis, v in zip(_AXES, vector) if v != 0.0},
                      key=_AXES.index)
        kind = "constant" if self.frequency == 0.0 else "orbit-rate"
        still = [axis for axis, amp in zip(_AXES, self.attitude_amplitude) if amp == 0.0]
        return (f"{kind} torque on {' and '.join(axes)} ({', '.join(parts)}): moves "
                f"yaw by {self.attitude_amplitude[0]:.4g} rad per N m"
                + (f", {' and '.join(still)} at rest" if still else ""))

    def as_dict(self) -> dict:
        return {"description": self.description(), "frequency_rad_s": self.frequency,
                "phase": self.phase,
                "torque_coefficients": dict(zip(("a0", "a1", "a2"), (list(v) for v in self.torque))),
                "attitude_amplitude_rad": dict(zip(_AXES, self.attitude_amplitude))}


def disturbance_coefficients(config: SatelliteConfig) -> tuple:
    """``(a0, a1, a2)``, each ``(3,)`` N m (body axes): the configured
    disturbance times ``disturbance_scale``, zeros if ``disturbance`` is off."""
    scale = config.disturbance_scale if config.disturbance else 0.0
    return tuple(scale * np.array(v, dtype=float)
                 for v in (config.disturbance_a0, config.disturbance_a1, config.disturbance_a2))


def augmented_model(config: SatelliteConfig) -> AugmentedModel:
    """The 18-state model of the module docstring for ``config`` at its
    nominal wheel momenta."""
    lm = linear_model(config)
    w = config.orbit_rate
    n = _DIST0 + 9
    a = np.zeros((n, n))
    a[:_N_PLANT, :_N_PLANT] = lm.a
    # First-order effect of the wheel momenta: the derivative of the linear
    # model's constant term (it is linear in h1, h2), from linear.py itself.
    h0 = np.array(config.nominal_wheel_momentum)
    for j in range(3):
        dh = np.zeros(3)
        dh[j] = 1.0
        a[:_N_PLANT, _N_PLANT + j] = linear_model(config, wheel_momentum=tuple(h0 + dh)).offset - lm.offset
    for i in range(3):
        k, p, q = _DIST0 + 3 * i, _DIST0 + 3 * i + 1, _DIST0 + 3 * i + 2
        a[:_N_PLANT, k] = lm.b_torque[:, i]
        a[:_N_PLANT, p] = lm.b_torque[:, i]
        a[p, q] = w
        a[q, p] = -w
    c = np.zeros((5, n))
    for row, col in enumerate((1, 2, _N_PLANT, _N_PLANT + 1, _N_PLANT + 2)):
        c[row, col] = 1.0
    states = (("yaw", "roll", "pitch", "yaw_rate", "roll_rate", "pitch_rate", "dh1", "dh2", "dh3")
              + tuple(f"{part}_{axis}" for axis in _AXES for part in ("const", "cos", "sin")))
    return AugmentedModel(a=a, c=c, state_names=states,
                          output_names=("roll", "pitch", "dh1", "dh2", "dh3"), orbit_rate=w)


def _null_space(matrix) -> np.ndarray:
    u, s, vh = np.linalg.svd(matrix)
    rank = int(np.sum(s > _PBH_RTOL * s[0]))
    return vh[rank:].conj().T


def _pbh_null_spaces(model: AugmentedModel):
    """``[(lambda, V)]`` for ``lambda = 0, j Omega``: ``V`` spans the
    eigenvectors of ``a`` at ``lambda`` that ``c`` cannot see."""
    n = model.a.shape[0]
    out = []
    for lam in (0.0, 1j * model.orbit_rate):
        out.append((lam, _null_space(np.vstack([lam * np.eye(n) - model.a, model.c.astype(complex)]))))
    return out


def _clean(x, scale):
    """Entries below ``1e-9 * scale`` (rounding in the null-space vectors) set
    to 0; the rest rounded to 12 significant digits."""
    return tuple(0.0 if abs(v) <= 1e-9 * scale else float(f"{v:.12g}") for v in x)


def _real_basis(model: AugmentedModel):
    """Real basis of the unobservable subspace, ``(18, m)``, and the phase of
    each column (the yaw motion it starts: constant, cos or sin)."""
    columns, phases = [], []
    for lam, vectors in _pbh_null_spaces(model):
        for v in vectors.T:
            if lam == 0.0:
                columns.append(np.real(v))
                phases.append("constant")
                continue
            # Rotate so the largest attitude component is real positive: the
            # real part then starts a cos(Omega t) motion, the imaginary part
            # a sin(Omega t) one.
            k = int(np.argmax(np.abs(v[:3])))
            v = v * np.conj(v[k]) / abs(v[k])
            columns += [np.real(v), np.imag(v)]
            phases += ["cos", "sin"]
    basis = np.array(columns).T if columns else np.zeros((model.a.shape[0], 0))
    return basis, phases


def unobservable_modes(config=None) -> list:
    """The real unobservable directions of the disturbance-augmented model
    from roll, pitch and the wheel momenta, as :class:`UnobservableMode`
    (for the paper's satellite: the constant yaw torque and the cos and sin
    phases of the orbit-rate yaw/roll pair)."""
    config = check_config(config)
    model = augmented_model(config)
    basis, phases = _real_basis(model)
    modes = []
    for v, phase in zip(basis.T, phases):
        torque = v[_DIST0:].reshape(3, 3)  # rows: axes; columns: const, cos, sin
        peak = np.max(np.abs(torque))
        coefficients = tuple(_clean(torque[:, j] / peak, 1.0) for j in range(3))
        amp = _attitude_amplitude(model, v / peak, phase)
        modes.append(UnobservableMode(
            frequency=0.0 if phase == "constant" else model.orbit_rate, phase=phase,
            torque=coefficients, attitude_amplitude=_clean(amp, max(amp.max(), 1e-300))))
    return modes


def _steady_max(m, b, a0, a1, a2, orbit_rate, outputs) -> np.ndarray:
    """Exact max over time of ``|x_i|`` in the steady state of
    ``x_dot = m x + b T``, ``T = a0 + a1 cos(Omega t) + a2 sin(Omega t)``,
    for the rows ``outputs``: ``|constant| + |phasor|``."""
    constant = np.linalg.solve(-m, b @ a0)
    phasor = np.linalg.solve(1j * orbit_rate * np.eye(m.shape[0]) - m, b @ (a1 - 1j * a2))
    return np.abs(constant[outputs]) + np.abs(phasor[outputs])


def _attitude_amplitude(model: AugmentedModel, z, phase) -> np.ndarray:
    """Amplitude of (yaw, roll, pitch) in the free motion from ``z``: ``z``
    itself for a constant mode; for ``z`` in the orbit-rate invariant
    subspace (``a^2 z = -Omega^2 z``) the motion is
    ``z cos(Omega t) + (a z / Omega) sin(Omega t)``."""
    if phase == "constant":
        return np.abs(z[:3])
    return np.hypot(z[:3], (model.a @ z)[:3] / model.orbit_rate)


def _paper_closed_loop(config, gains: Gains, couple_yaw: bool):
    """``(m, b)`` of the stage-1 loop with perfect measurement: state
    ``(x, integral of roll, integral of pitch)``, input the disturbance."""
    a_dec = linear_model(config).a.copy()
    measured = (1, 2, 4, 5)  # roll and pitch angles and rates
    for axis in range(3):
        own = (axis, axis + 3)
        for col in measured:
            if col not in own:
                a_dec[3 + axis, col] = 0.0  # cancelled by h_dot_d (§5.1)
    if not couple_yaw:
        a_dec[4:6, (0, 3)] = 0.0
    big_a, big_b, big_c = config.inertia
    m = np.zeros((8, 8))
    m[:6, :6] = a_dec
    m[3, 0] -= gains.k_p1 / big_a
    m[3, 3] -= gains.k_d1 / big_a
    m[4, 1] -= gains.k_p2 / big_b
    m[4, 4] -= gains.k_d2 / big_b
    m[4, 6] -= gains.k_i2 / big_b
    m[5, 2] -= gains.k_p3 / big_c
    m[5, 5] -= gains.k_d3 / big_c
    m[5, 7] -= gains.k_i3 / big_c
    m[6, 1] = m[7, 2] = 1.0
    eig = np.linalg.eigvals(m)
    # A zero integral gain leaves an uncontrolled integrator state that the
    # attitude does not feel; every other eigenvalue must be stable.
    drop = [6] if gains.k_i2 == 0.0 else []
    drop += [7] if gains.k_i3 == 0.0 else []
    if drop:
        keep = [i for i in range(8) if i not in drop]
        m = m[np.ix_(keep, keep)]
        eig = np.linalg.eigvals(m)
    if np.max(eig.real) >= 0.0:
        raise ValueError(f"the gains {gains.source!r} do not stabilise the linear closed loop of this "
                         f"satellite (largest real part of a pole {np.max(eig.real):.3g} 1/s)")
    b = np.zeros((m.shape[0], 3))
    b[:6] = linear_model(config).b_torque
    return m, b


def _floor(config, gains, couple_yaw) -> dict:
    config = check_config(config)
    gains = paper_gains(config) if gains is None else gains
    if not isinstance(gains, Gains):
        raise ValueError(f"gains must be a baselines.gains.Gains or None, got {type(gains).__name__}")
    m, b = _paper_closed_loop(config, gains, couple_yaw)
    a0, a1, a2 = disturbance_coefficients(config)
    return dict(zip(_AXES, map(float, _steady_max(m, b, a0, a1, a2, config.orbit_rate, [0, 1, 2]))))


def perfect_yaw_floor(config=None, gains=None) -> dict:
    """Steady-state max ``|yaw|, |roll|, |pitch|`` (rad) of the paper's closed
    loop (eq. 20 with ``gains``, default :func:`~baselines.gains.paper_gains`)
    with every state measured perfectly, against the configured disturbance.
    ``ValueError`` if the gains do not stabilise the linear loop."""
    return _floor(config, gains, couple_yaw=True)


def decoupled_loop_floor(config=None, gains=None) -> dict:
    """As :func:`perfect_yaw_floor`, each loop against its own axis's torque
    only: the yaw terms of roll and pitch (eq. 20) left out."""
    return _floor(config, gains, couple_yaw=False)


_SPLITS = ("orthogonal", "roll_pitch")


def yaw_blind_floor(config=None, split: str = "orthogonal") -> dict:
    """The yaw-blind floor: max ``|yaw|, |roll|, |pitch|`` (rad) of the
    open-loop motion caused by the unobservable part of the configured
    disturbance, which no linear time-invariant controller without a yaw
    measurement can change (module docstring).

    ``split="orthogonal"`` (default): the orthogonal projection onto the
    unobservable directions, the smallest max that such a controller can
    guarantee on both the disturbance and its mirror image (same size, same
    measurements).  ``split="roll_pitch"``: the projection along the roll
    and pitch torques, i.e. what is left when every roll and pitch torque is
    rejected and no yaw torque is (the steady state of a controller whose
    disturbance model is roll and pitch torque only, as
    :class:`baselines.lqg.LQGBaseline`): the yaw torque's response with
    roll held at rest.  The two agree when the disturbance's yaw torque lies
    in the unobservable directions, as the paper's does."""
    if split not in _SPLITS:
        raise ValueError(f"split={split!r}: must be one of {_SPLITS}")
    config = check_config(config)
    model = augmented_model(config)
    basis, phases = _real_basis(model)
    a0, a1, a2 = disturbance_coefficients(config)
    # The disturbance part of the augmented state at t = 0 is (a0, a1, a2)
    # per axis (yaw first).
    target = np.column_stack([a0, a1, a2]).ravel()
    if basis.shape[1] == 0 or not target.any():
        return dict.fromkeys(_AXES, 0.0)
    coeff = _split_coefficients(basis, target, split)
    floor = sum(_motion_parts(model, basis, phases, coeff))
    return dict(zip(_AXES, _clean(floor, _rounding_unit(model, basis, phases) * np.abs(target).max())))


def _split_coefficients(basis, target, split) -> np.ndarray:
    """Coefficients on ``basis`` (the unobservable directions of the
    18-state model) of the unobservable part of the disturbance ``target``
    (``(a0, a1, a2)`` per axis, yaw first), split as :func:`yaw_blind_floor`
    says."""
    if split == "orthogonal":
        coeff, *_ = np.linalg.lstsq(basis[_DIST0:_DIST0 + 9], target, rcond=None)
        return coeff
    # The unobservable element with the disturbance's yaw coefficients;
    # the rest is roll and pitch torque.
    yaw_rows = basis[_DIST0:_DIST0 + 3]
    if np.linalg.matrix_rank(yaw_rows) < basis.shape[1]:
        raise ValueError("split='roll_pitch': an unobservable direction carries no yaw torque; "
                         "the split along roll and pitch torques is not defined for this satellite")
    coeff, *_ = np.linalg.lstsq(yaw_rows, target[:3], rcond=None)
    return coeff


def _motion_parts(model, basis, phases, coeff) -> tuple:
    """``(|constant|, swing)``, each (yaw, roll, pitch) in rad, of the free
    motion from ``basis @ coeff``: the constant modes' part stays put, the
    orbit-rate part swings; the max over time of ``|angle|`` is their sum."""
    parts = []
    for constant in (True, False):
        cols = [i for i, ph in enumerate(phases) if (ph == "constant") == constant]
        parts.append(_attitude_amplitude(model, basis[:, cols] @ coeff[cols], "constant" if constant else "cos")
                     if cols else np.zeros(3))
    return tuple(parts)


def _rounding_unit(model, basis, phases) -> float:
    """The motion (rad) the most sensitive unobservable mode makes per N m of
    its largest torque coefficient.  Roll and pitch are measured, so the
    unobservable motion leaves them at rest, and a disturbance with no
    unobservable part moves nothing: what is left there is rounding, ~1e-16
    of this times the largest coefficient."""
    return max(_attitude_amplitude(model, basis[:, i] / np.abs(basis[_DIST0:_DIST0 + 9, i]).max(), ph).max()
               for i, ph in enumerate(phases))


#: The constant sensor biases of :func:`biased_model`, in the order of its
#: states 18-22: earth-sensor roll and pitch (rad), tachometers of wheels
#: 1-3 (N m s; wheel 1 along b1 is the yaw wheel, 3 the pitch bias wheel).
BIAS_NAMES = ("earth_sensor_roll", "earth_sensor_pitch", "tachometer_1", "tachometer_2", "tachometer_3")
_BIAS0 = _DIST0 + 9
_BIAS_LABELS = ("earth-sensor roll bias", "earth-sensor pitch bias", "yaw-wheel tachometer bias",
                "roll-wheel tachometer bias", "pitch-wheel tachometer bias")
_BIAS_UNITS = ("rad", "rad", "N m s", "N m s", "N m s")


@dataclass(frozen=True)
class BiasMode:
    """One constant direction of :func:`biased_model` that its outputs cannot
    see, in reduced form: ``bias`` (one coefficient per
    :data:`BIAS_NAMES`, the first non-zero one 1) with ``yaw_torque`` (the
    constant yaw torque coefficient, N m; 0 when the model has no
    constant-torque states), the constant ``torque`` (yaw, roll, pitch; N m)
    and the constant ``attitude`` (yaw, roll, pitch; rad) that go with it.
    A bias alone is invisible when it heads a mode whose other bias
    coefficients are 0."""

    bias: tuple
    yaw_torque: float
    torque: tuple
    attitude: tuple

    def description(self) -> str:
        biases = [f"{c:+.4g} {unit} {label}" for c, label, unit in zip(self.bias, _BIAS_LABELS, _BIAS_UNITS)
                  if c != 0.0]
        what = " with ".join(biases) if biases else f"constant yaw torque {self.yaw_torque:+.4g} N m"
        held = [f"{axis} {v:+.4g} N m" for axis, v in zip(_AXES, self.torque) if v != 0.0]
        moved = [f"{axis} {v:+.4g} rad" for axis, v in zip(_AXES, self.attitude) if v != 0.0]
        return (f"{what}: attitude {', '.join(moved) if moved else 'at rest'}"
                + (f", held by a constant torque ({', '.join(held)})" if held else ", no torque"))

    def as_dict(self) -> dict:
        return {"description": self.description(), "bias": dict(zip(BIAS_NAMES, self.bias)),
                "yaw_torque_N_m": self.yaw_torque, "torque_N_m": dict(zip(_AXES, self.torque)),
                "attitude_rad": dict(zip(_AXES, self.attitude))}


def biased_model(config=None, constant_torque: bool = True) -> AugmentedModel:
    """:func:`augmented_model` with the five constant biases of
    :data:`BIAS_NAMES` appended as states 18-22 (``b_dot = 0``): the outputs
    become roll + ``b_roll``, pitch + ``b_pitch`` and ``dh_j + b_j`` (the
    tachometers read wheel momentum).  ``constant_torque=False`` leaves out
    the three constant disturbance-torque states (the model of a controller
    that knows the constant torque), so the state count is 20 instead of 23."""
    config = check_config(config)
    base = augmented_model(config)
    n = base.a.shape[0] + len(BIAS_NAMES)
    a = np.zeros((n, n))
    a[:_BIAS0, :_BIAS0] = base.a
    c = np.zeros((base.c.shape[0], n))
    c[:, :_BIAS0] = base.c
    for row in range(len(BIAS_NAMES)):
        c[row, _BIAS0 + row] = 1.0  # output rows: roll, pitch, dh1, dh2, dh3
    names = base.state_names + tuple(f"bias_{name}" for name in BIAS_NAMES)
    if not constant_torque:
        keep = [i for i in range(n) if not names[i].startswith("const_")]
        a, c, names = a[np.ix_(keep, keep)], c[:, keep], tuple(names[i] for i in keep)
    return AugmentedModel(a=a, c=c, state_names=names, output_names=base.output_names,
                          orbit_rate=base.orbit_rate)


def _reduced_columns(vectors, rows) -> np.ndarray:
    """``vectors @ R`` (columns recombined) such that ``vectors[rows]``
    becomes reduced column echelon form: each column has a leading 1 at its
    own coordinate of ``rows`` and 0 at the others' (Gauss-Jordan with
    partial pivoting on the transposed coordinates)."""
    v = np.array(vectors, dtype=float).T  # rows: vectors
    coords = list(rows)
    lead = 0
    for col in coords:
        if lead == v.shape[0]:
            break
        pivot = lead + int(np.argmax(np.abs(v[lead:, col])))
        if abs(v[pivot, col]) <= 1e-9 * np.abs(v[:, coords]).max():
            continue
        v[[lead, pivot]] = v[[pivot, lead]]
        v[lead] /= v[lead, col]
        for other in range(v.shape[0]):
            if other != lead:
                v[other] -= v[other, col] * v[lead]
        lead += 1
    return v.T


def bias_modes(config=None, constant_torque: bool = True) -> list:
    """The constant directions of :func:`biased_model` that roll, pitch and
    the wheel momenta cannot see, as :class:`BiasMode` in reduced form
    (for the paper's satellite with the constant torques unknown: the
    constant yaw torque and one mode per bias, each bias alone invisible;
    without them: the roll- and pitch-wheel tachometer biases alone, and the
    earth-sensor roll bias only together with the yaw-wheel one).  The
    orbit-rate directions are :func:`unobservable_modes`' and carry no
    bias."""
    config = check_config(config)
    model = biased_model(config, constant_torque)
    names = model.state_names
    vectors = _null_space(np.vstack([-model.a, model.c])).real
    coords = ([names.index("const_yaw")] if constant_torque else []) + \
        [names.index(f"bias_{b}") for b in BIAS_NAMES]
    modes = []
    for v in _reduced_columns(vectors, coords).T:
        torque = [v[names.index(f"const_{axis}")] if constant_torque else 0.0 for axis in _AXES]
        scale = max(np.abs(v).max(), 1e-300)
        modes.append(BiasMode(
            bias=_clean(v[[names.index(f"bias_{b}") for b in BIAS_NAMES]], scale),
            yaw_torque=_clean([torque[0]], scale)[0], torque=_clean(torque, scale),
            attitude=_clean(v[:3], scale)))
    return modes


def _bias_response(config):
    """``(offset, gain, swing)`` of the yaw-blind floor with biases at
    ``config``'s wheel momenta: the floor per axis is
    ``|offset + gain @ b| + swing`` (rad) for the biases ``b`` of
    :data:`BIAS_NAMES` as the model sees them.  ``offset`` (3,) and
    ``swing`` (3,) are the constant and orbit-rate parts of the motion the
    disturbance's unobservable part causes, split along the roll and pitch
    torques; ``gain`` (3, 5) the constant attitude per unit of each bias."""
    model = biased_model(config)
    basis, phases = _real_basis(model)
    # The biases and the yaw torque are given, the roll and pitch torques
    # are what the controller estimates and rejects: the unobservable
    # element with the given bias and yaw coordinates is unique when this
    # square block is invertible.
    rows = list(range(_DIST0, _DIST0 + 3)) + list(range(_BIAS0, _BIAS0 + len(BIAS_NAMES)))
    block = basis[rows]
    if block.shape[0] != block.shape[1] or np.linalg.matrix_rank(block) < block.shape[1]:
        raise ValueError("the unobservable directions of this satellite with sensor biases are not fixed by "
                         "the biases and the yaw torque; the bias floor is not defined for it")
    a0, a1, a2 = disturbance_coefficients(config)
    const = [i for i, ph in enumerate(phases) if ph == "constant"]

    def motion(target):
        coeff = np.linalg.solve(block, target)
        return basis[:3, const] @ coeff[const], _motion_parts(model, basis, phases, coeff)[1]

    offset, swing = motion(np.concatenate([[a0[0], a1[0], a2[0]], np.zeros(len(BIAS_NAMES))]))
    gain = np.column_stack([motion(np.eye(3 + len(BIAS_NAMES))[3 + j])[0] for j in range(len(BIAS_NAMES))])
    unit = _rounding_unit(model, basis, phases)
    size = max(abs(a0[0]), abs(a1[0]), abs(a2[0]))
    return (np.array(_clean(offset, unit * size)), np.array([_clean(g, np.abs(gain).max()) for g in gain.T]).T,
            np.array(_clean(swing, unit * size)))


def _bias_vector(name, value, size) -> np.ndarray:
    v = np.array(value, dtype=float).ravel()
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}={value!r}: must be {size} finite numbers")
    return v


def _true_momentum_config(config, bias, scale):
    """``config`` at the pitch-wheel momentum a controller holding the
    tachometer reading at ``bias_momentum`` really flies:
    ``(H - b3) / (1 + s3)``."""
    pitch = (config.bias_momentum - bias[2]) / (1.0 + scale[2])
    return config.replace(bias_momentum=pitch)


def _check_scale(name, scale):
    if np.any(scale <= -1.0):
        raise ValueError(f"{name}={tuple(scale.tolist())!r}: each must be > -1 (reading = (1 + s) h + b)")


def bias_floor(config=None, earth_sensor_bias=(0.0, 0.0), tachometer_bias=(0.0, 0.0, 0.0),
               tachometer_scale_error=(0.0, 0.0, 0.0)) -> dict:
    """The yaw-blind floor with constant sensor biases: max ``|yaw|, |roll|,
    |pitch|`` (rad) of the motion no LTI controller that does not know the
    constant disturbance torque can change (docs/limits.md).

    ``earth_sensor_bias`` ``(roll, pitch)`` rad, ``tachometer_bias`` (3) N m
    s and ``tachometer_scale_error`` (3) as the simulator applies them
    (reading = true + bias; tachometer reading ``(1 + s) h + b``).  A
    controller holding the readings at their nominal values flies the true
    momenta ``h_j = -b_j / (1 + s_j)`` (transverse) and
    ``(H - b3) / (1 + s3)`` (pitch) and the true roll and pitch at minus the
    earth-sensor bias: for the paper's satellite the floor is
    ``|b_roll|``, ``|b_pitch|`` and, for yaw,
    ``|a0_yaw + Omega h2| / b1 + |a1_yaw - j a2_yaw| / |a2 Omega|`` at that
    pitch momentum.  The yaw-wheel tachometer bias reads as a constant roll
    torque, which the controller rejects: it adds nothing."""
    config = check_config(config)
    earth = _bias_vector("earth_sensor_bias", earth_sensor_bias, 2)
    tach = _bias_vector("tachometer_bias", tachometer_bias, 3)
    scale = _bias_vector("tachometer_scale_error", tachometer_scale_error, 3)
    _check_scale("tachometer_scale_error", scale)
    offset, gain, swing = _bias_response(_true_momentum_config(config, tach, scale))
    # The pitch wheel's reading error is in the model's momentum already.
    seen = np.concatenate([earth, tach[:2] / (1.0 + scale[:2]), [0.0]])
    return dict(zip(_AXES, map(float, np.abs(offset + gain @ seen) + swing)))


def _half_range(name, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a finite half-range >= 0") from None
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"{name}={value!r}: must be a finite half-range >= 0")
    return value


def _nodes(half, n, ends) -> np.ndarray:
    """``n`` midpoint nodes of ``[-half, half]`` (``ends``: ``n`` equally
    spaced nodes from end to end); the single node 0 for ``half = 0``."""
    if half == 0.0:
        return np.zeros(1)
    if ends:
        return np.linspace(-half, half, n)
    return half * ((2.0 * np.arange(n) + 1.0) / n - 1.0)


def _grid_statistics(config, earth, tach, scale, n, ends) -> tuple:
    """``(mean, worst-axis mean, max, worst-axis max)`` of the per-axis
    :func:`bias_floor` over a tensor grid of the uniform draws
    (:func:`_nodes`: ``n`` nodes per bias, 4 midpoints or the 2 ends for the
    smooth pitch-momentum and scale-error axes)."""
    smooth = 2 if ends else 4
    total, worst_total, count = np.zeros(3), 0.0, 0
    peak, worst_peak = np.zeros(3), 0.0
    for b3 in _nodes(tach, smooth, ends):
        for s3 in _nodes(scale, smooth, ends):
            offset, gain, swing = _bias_response(_true_momentum_config(
                config, np.array([0.0, 0.0, b3]), np.array([0.0, 0.0, s3])))
            # Only the biases that move the attitude need a grid axis (for the
            # paper's satellite the earth-sensor ones and the roll-wheel
            # tachometer); a tachometer's scale error divides its bias.
            draws = [(j, j >= 2) for j in range(4) if np.any(gain[:, j] != 0.0)]
            axes = []
            for j, tachometer in draws:
                axes.append(_nodes(tach if tachometer else earth, n, ends))
                if tachometer:
                    axes.append(_nodes(scale, smooth, ends))
            mesh = [m.ravel() for m in np.meshgrid(*axes, indexing="ij")] if axes else []
            value = np.repeat(offset[:, None], mesh[0].size if mesh else 1, axis=1)
            k = 0
            for j, tachometer in draws:
                seen = mesh[k] / (1.0 + mesh[k + 1]) if tachometer else mesh[k]
                k += 2 if tachometer else 1
                value += gain[:, j:j + 1] * seen
            floors = np.abs(value) + swing[:, None]
            total += floors.sum(axis=1)
            worst_total += floors.max(axis=0).sum()
            count += floors.shape[1]
            peak = np.maximum(peak, floors.max(axis=1))
            worst_peak = max(worst_peak, float(floors.max()))
    return total / count, worst_total / count, peak, worst_peak


def bias_draw_floor(config=None, earth_sensor_bias=0.0, tachometer_bias=0.0, tachometer_scale_error=0.0,
                    nodes: int = 48) -> dict:
    """:func:`bias_floor` over a per-episode draw, each bias and scale error
    uniform on ``[-half, half]`` per axis, independent: the half-ranges
    ``earth_sensor_bias`` (rad), ``tachometer_bias`` (N m s) and
    ``tachometer_scale_error``.  Returns ``expected_rad`` (the mean, by the
    midpoint rule on ``nodes`` nodes per bias) and ``worst_rad`` (the max:
    the floor is ``|affine|`` in the biases and falls as the pitch momentum
    grows, so it peaks at a corner of the draw, where this grid has nodes),
    each ``{yaw, roll, pitch, worst_axis}``."""
    config = check_config(config)
    earth = _half_range("earth_sensor_bias", earth_sensor_bias)
    tach = _half_range("tachometer_bias", tachometer_bias)
    scale = _half_range("tachometer_scale_error", tachometer_scale_error)
    if scale >= 1.0:
        raise ValueError(f"tachometer_scale_error={scale!r}: must be < 1 (reading = (1 + s) h + b)")
    if not isinstance(nodes, int) or nodes < 2:
        raise ValueError(f"nodes={nodes!r}: must be an integer >= 2")
    mean, worst_mean, _, _ = _grid_statistics(config, earth, tach, scale, nodes, ends=False)
    _, _, peak, worst_peak = _grid_statistics(config, earth, tach, scale, 5, ends=True)
    return {"expected_rad": {**dict(zip(_AXES, map(float, mean))), "worst_axis": float(worst_mean)},
            "worst_rad": {**dict(zip(_AXES, map(float, peak))), "worst_axis": worst_peak},
            "half_ranges": {"earth_sensor_bias_rad": earth, "tachometer_bias_N_m_s": tach,
                            "tachometer_scale_error": scale},
            "nodes": nodes}


#: Wheels whose failure :func:`failed_wheel_floor` analyses: the yaw wheel
#: (index 0, along b1) and the roll wheel (1, along b2).  Without the pitch
#: wheel (2) the bias momentum, and with it the gyroscopic stiffness the
#: linear model of docs/physics.md §4 rests on, is gone: no linear floor.
FAILABLE_WHEELS = {0: "yaw", 1: "roll"}


def _check_wheel(wheel) -> int:
    if isinstance(wheel, bool) or not isinstance(wheel, (int, np.integer)) or int(wheel) not in FAILABLE_WHEELS:
        raise ValueError(f"wheel={wheel!r}: must be 0 (the yaw wheel) or 1 (the roll wheel); without the pitch "
                         "wheel (2) the bias momentum is lost and the linear model has no floor to give")
    return int(wheel)


def _failed_wheel_plant(config, wheel):
    """``(a, b, c_blind)`` of the plant with ``wheel`` failed: the attitude
    (6), the remaining transverse wheel's momentum deviation (the failed
    wheel's has decayed to 0; the pitch wheel's acts on the attitude only
    at second order), inputs the remaining transverse and the pitch wheel
    torques, outputs roll, pitch and the remaining transverse momentum."""
    lm = linear_model(config)
    kept = 1 - wheel
    model = augmented_model(config)
    a = np.zeros((7, 7))
    a[:6, :6] = lm.a
    a[:6, 6] = model.a[:_N_PLANT, _N_PLANT + kept]
    b = np.zeros((7, 2))
    b[:6, 0] = lm.b_wheel[:, kept]
    b[:6, 1] = lm.b_wheel[:, 2]
    b[6, 0] = 1.0
    c = np.zeros((3, 7))
    c[0, 1] = c[1, 2] = c[2, 6] = 1.0
    return a, b, c


def _pbh_defects(a, m, observe: bool) -> list:
    """Eigenvalues of ``a`` with real part >= 0 at which ``(a, m)`` loses
    rank: uncontrollable (``m`` = b) or unobservable (``observe``, ``m`` = c)."""
    n = a.shape[0]
    out = []
    for lam in np.linalg.eigvals(a):
        if lam.real < -1e-9 * max(1.0, abs(lam)):
            continue
        pencil = np.vstack([lam * np.eye(n) - a, m]) if observe else np.hstack([lam * np.eye(n) - a, m])
        s = np.linalg.svd(pencil, compute_uv=False)  # n values either way
        if s[-1] <= _PBH_RTOL * s[0]:
            out.append(complex(lam))
    return out


def _drop_rounding(v) -> np.ndarray:
    """``v`` with the entries below ``1e-9`` of its largest set to 0."""
    v = np.array(v, dtype=complex)
    v[np.abs(v) <= 1e-9 * np.abs(v).max()] = 0.0
    return v


def _min_max_two(k, alpha, beta) -> complex:
    """The complex ``z`` minimising ``max_i (k_i + |alpha_i + beta_i z|)``,
    ``i = 1, 2``.  Moving ``z`` towards the segment between the two centres
    ``-alpha_i / beta_i`` shortens both distances, so the minimum is on that
    segment, where one term rises and the other falls linearly."""
    live = [i for i in range(2) if abs(beta[i]) > 0.0]
    if not live:
        return 0j
    if len(live) == 1:
        return -alpha[live[0]] / beta[live[0]]
    z1, z2 = -alpha[0] / beta[0], -alpha[1] / beta[1]
    length = abs(z2 - z1)
    if length == 0.0:
        return z1
    rise, fall = abs(beta[0]) * length, abs(beta[1]) * length
    t = min(1.0, max(0.0, (k[1] + fall - k[0]) / (rise + fall)))
    return z1 + t * (z2 - z1)


def _failed_wheel(config, wheel, yaw_measured) -> dict:
    """:func:`failed_wheel_floor` with its parts (docstring there)."""
    config = check_config(config)
    wheel = _check_wheel(wheel)
    a, b, c = _failed_wheel_plant(config, wheel)
    if yaw_measured:
        c = np.vstack([c, np.eye(7)[0]])
    problems = [f"uncontrollable mode {lam:.3g} 1/s" for lam in _pbh_defects(a, b, observe=False)]
    problems += [f"undetectable mode {lam:.3g} 1/s" for lam in _pbh_defects(a, c, observe=True)]
    if problems:
        raise ValueError(f"with the {FAILABLE_WHEELS[wheel]} wheel failed no linear controller stabilises this "
                         f"satellite ({'; '.join(problems)}): there is no floor")
    a0, a1, a2 = disturbance_coefficients(config)
    if yaw_measured:
        blind, phase = np.zeros(3), (a0, a1, a2)
    else:
        # The unobservable part flies its open-loop motion whatever the
        # controller does (docs/limits.md); the rest, roll and pitch torque,
        # is what the remaining wheels answer.
        model = augmented_model(config)
        basis, phases = _real_basis(model)
        target = np.column_stack([a0, a1, a2]).ravel()
        coeff = _split_coefficients(basis, target, "roll_pitch") if basis.shape[1] else np.zeros(0)
        blind = sum(_motion_parts(model, basis, phases, coeff)) if basis.shape[1] else np.zeros(3)
        blind = np.array(_clean(blind, _rounding_unit(model, basis, phases) * max(np.abs(target).max(), 1e-300)))
        rest = np.array(_clean(target - basis[_DIST0:_DIST0 + 9] @ coeff,
                               max(np.abs(target).max(), 1e-300))).reshape(3, 3)
        phase = (rest[:, 0], rest[:, 1], rest[:, 2])
    # Steady state of the roll/yaw pair (pitch is decoupled from it at the
    # nominal momenta (0, 0, H) and keeps its wheel, which holds it at rest):
    # unknowns (psi1, psi2, dh) at s = 0 and s = j Omega, dh the remaining
    # transverse wheel's momentum, its torque s dh (0 at s = 0: a constant
    # torque would ramp the momentum and the gyroscopic torque with it).
    w = config.orbit_rate
    b_torque = linear_model(config).b_torque
    rows, cols = [3, 4], [0, 1]
    solution = {}
    for s, torque in ((0.0, phase[0]), (1j * w, phase[1] - 1j * phase[2])):
        k = np.zeros((2, 3), dtype=complex)
        k[:, :2] = s * s * np.eye(2) - a[np.ix_(rows, cols)] - s * a[np.ix_(rows, [3, 4])]
        k[:, 2] = -a[rows, 6] - s * b[rows, 0]
        rhs = (b_torque @ np.asarray(torque, dtype=complex))[rows]
        particular, *_ = np.linalg.lstsq(k, rhs, rcond=None)
        if np.linalg.norm(k @ particular - rhs) > 1e-9 * max(np.linalg.norm(rhs), 1e-300):
            raise ValueError(f"with the {FAILABLE_WHEELS[wheel]} wheel failed the steady state at "
                             f"{abs(s):.4g} rad/s does not exist (resonant): the floor is infinite")
        null = _null_space(k.astype(complex))
        if null.shape[1] != 1:
            raise ValueError(f"with the {FAILABLE_WHEELS[wheel]} wheel failed the steady state at "
                             f"{abs(s):.4g} rad/s is not fixed by one momentum; no floor computed")
        # Structural zeros (the momentum at s = 0 drives one axis; at
        # j Omega, by b1 - A Omega^2 = -a2 Omega, it swings yaw with roll at
        # rest) come out as rounding: set them to 0.
        solution[s != 0.0] = (_drop_rounding(particular), _drop_rounding(null[:, 0]))
    # The constant: the remaining wheel's momentum drives one axis only (h2
    # yaw, h1 roll); it takes that axis's constant to 0, the other is forced.
    particular, null = solution[False]
    free = int(np.argmax(np.abs(null[:2])))
    constant = particular - particular[free] / null[free] * null
    # The orbit-rate phasor: one complex momentum amplitude left to share
    # the worst axis between yaw and roll.
    particular, null = solution[True]
    held = blind[:2] + np.abs(constant[:2].real)
    phasor = particular + _min_max_two(held, particular[:2], null[:2]) * null
    scale = max(np.abs(constant[:2]).max(), np.abs(phasor[:2]).max(), blind.max(), 1e-300)
    const = np.array(_clean(np.append(np.abs(constant[:2].real), 0.0), scale))
    swing = np.array(_clean(np.append(np.abs(phasor[:2]), 0.0), scale))
    floor = blind + const + swing
    # blind + |response| is the max over time of |blind motion + response|
    # when they do not share an axis; on a shared axis it bounds it above.
    exact = bool(np.all((blind == 0.0) | (const + swing == 0.0)))
    return {"floor": dict(zip(_AXES, map(float, floor))),
            "unobservable_part": dict(zip(_AXES, map(float, blind))),
            "constant": dict(zip(_AXES, map(float, const))), "swing": dict(zip(_AXES, map(float, swing))),
            "remaining_wheel_momentum_N_m_s": {"wheel": 1 - wheel, "constant": float(constant[2].real),
                                               "amplitude": float(abs(phasor[2]))},
            "exact": exact}


def failed_wheel_floor(config=None, wheel: int = 0, yaw_measured: bool = False) -> dict:
    """The floor, max ``|yaw|, |roll|, |pitch|`` (rad) in steady state
    against the configured disturbance, with transverse ``wheel`` (0 yaw,
    1 roll) failed and no coil torque: the best any LTI controller using the
    two remaining wheels can do (``yaw_measured``: with every state
    measured; else with roll, pitch and the wheel momenta only, where the
    yaw-blind motion of :func:`yaw_blind_floor` (``split="roll_pitch"``)
    comes on top).  A constant torque on an axis is taken by the other
    transverse wheel's momentum (the orbit turns it into a torque), so with
    the yaw wheel failed a constant roll torque is held by the roll
    stiffness, ``psi2 = a0_roll / c2``, and with the roll wheel failed a
    constant yaw torque by the yaw stiffness, ``psi1 = a0_yaw / b1``;
    the orbit-rate part is shared between yaw and roll by the remaining
    wheel's momentum swing.  ``ValueError`` when no linear floor exists:
    a failed pitch wheel, a loop no controller stabilises, a resonant
    steady state."""
    return _failed_wheel(config, wheel, yaw_measured)["floor"]


def failed_wheel_limits(config=None, wheel: int = 0) -> dict:
    """The JSON of ``sat-attitude limits --failed-wheel``: both variants of
    :func:`failed_wheel_floor` with their parts, and the fault-free
    yaw-blind floor for comparison."""
    config = check_config(config)
    a0, a1, a2 = disturbance_coefficients(config)
    return {"failed_wheel": _check_wheel(wheel), "failed_axis": FAILABLE_WHEELS[int(wheel)],
            "yaw_measured": _failed_wheel(config, wheel, True),
            "yaw_blind": _failed_wheel(config, wheel, False),
            "fault_free_yaw_blind_floor_rad": yaw_blind_floor(config, split="roll_pitch"),
            "disturbance_N_m": {"a0": a0.tolist(), "a1": a1.tolist(), "a2": a2.tolist()},
            "bias_momentum_N_m_s": config.bias_momentum, "orbit_rate_rad_s": config.orbit_rate}


def limits(config=None, gains=None) -> dict:
    """The JSON of ``sat-attitude limits``: ``perfect_yaw_floor_rad``,
    ``decoupled_loop_floor_rad``, ``yaw_blind_floor_rad``,
    ``roll_pitch_rejection_floor_rad`` (:func:`yaw_blind_floor` with
    ``split="roll_pitch"``; each ``{yaw, roll, pitch}``, rad),
    ``unobservable_modes`` (descriptions) and what they were computed for."""
    config = check_config(config)
    gains = paper_gains(config) if gains is None else gains
    a0, a1, a2 = disturbance_coefficients(config)
    return {
        "perfect_yaw_floor_rad": perfect_yaw_floor(config, gains),
        "decoupled_loop_floor_rad": decoupled_loop_floor(config, gains),
        "yaw_blind_floor_rad": yaw_blind_floor(config),
        "roll_pitch_rejection_floor_rad": yaw_blind_floor(config, split="roll_pitch"),
        "unobservable_modes": [m.as_dict() for m in unobservable_modes(config)],
        "gains": gains.as_dict(),
        "disturbance_N_m": {"a0": a0.tolist(), "a1": a1.tolist(), "a2": a2.tolist()},
        "bias_momentum_N_m_s": config.bias_momentum,
        "orbit_rate_rad_s": config.orbit_rate,
    }


def parse_overrides(items) -> dict:
    """``["field=value", ...]`` to ``{field: value}``.  Values are read with
    :func:`ast.literal_eval` (numbers, booleans, ``None``, tuples; never
    ``eval``); ``true``/``false`` are booleans and anything else that is not
    a literal stays a string (``magnetic_field=tilted_dipole``).
    ``ValueError`` names a malformed item or an unknown field."""
    out = {}
    for item in items or ():
        name, sep, text = str(item).partition("=")
        name = name.strip()
        if not sep or not name.isidentifier():
            raise ValueError(f"--set {item!r}: must be field=value")
        text = text.strip()
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = ast.literal_eval(text)
            except (ValueError, SyntaxError):
                value = text
        out[name] = value
    try:
        SatelliteConfig.check_field_names(out)
    except TypeError as e:
        raise ValueError(str(e)) from None
    return out


def _format(result: dict) -> str:
    lines = ["| floor | yaw (rad) | roll (rad) | pitch (rad) |", "|---|---|---|---|"]
    for key, label in (("perfect_yaw_floor_rad", "paper's gains, perfect measurement"),
                       ("decoupled_loop_floor_rad", "paper's gains, each loop against its own torque"),
                       ("yaw_blind_floor_rad", "any LTI controller without a yaw measurement"),
                       ("roll_pitch_rejection_floor_rad", "roll and pitch torques rejected, yaw torque not")):
        v = result[key]
        lines.append(f"| {label} | {v['yaw']:.4g} | {v['roll']:.4g} | {v['pitch']:.4g} |")
    lines.append("")
    lines.append("Disturbance modes the earth sensor and tachometers cannot see:")
    lines += [f"- {m['description']}" for m in result["unobservable_modes"]]
    return "\n".join(lines)


def _active_sensing(args, config):
    """``--sensing-bound`` / ``--fragility``: ``(text, result)``."""
    from . import active_sensing

    if args.sensing_bound:
        rows = active_sensing.yaw_information_bound(config)
        return active_sensing.format_bound(rows), rows
    if args.set:
        raise ValueError("--fragility flies the scenario's satellite; --set does not apply")
    rows = active_sensing.fragility(seed=args.seed)
    if args.plot:
        active_sensing.plot_fragility(rows, args.plot)
    return active_sensing.format_fragility(rows), rows


def _row(label, v) -> str:
    worst = v.get("worst_axis", max(v[axis] for axis in _AXES))
    return f"| {label} | {v['yaw']:.4g} | {v['roll']:.4g} | {v['pitch']:.4g} | {worst:.4g} |"


_HEADER = "| yaw (rad) | roll (rad) | pitch (rad) | worst axis (rad) |"


def _bias_modes_text(modes) -> list:
    return ["", "What roll, pitch and the tachometers cannot tell apart, the constant torques unknown "
                "(per unit of the first bias):"] + [f"- {m['description']}" for m in modes]


def _biases(args, config):
    """``--bias`` / ``--tachometer-bias`` / ``--tachometer-scale-error``:
    ``(text, result)``."""
    earth = tuple(args.bias or (0.0, 0.0))
    tach = tuple(args.tachometer_bias or (0.0, 0.0, 0.0))
    scale = tuple(args.tachometer_scale_error or (0.0, 0.0, 0.0))
    if any(v <= -1.0 for v in scale):
        raise ValueError(f"--tachometer-scale-error {' '.join(map(str, scale))}: each must be > -1 "
                         "(reading = (1 + s) h + b)")
    floor = bias_floor(config, earth, tach, scale)
    modes = [m.as_dict() for m in bias_modes(config)]
    result = {"bias_floor_rad": floor, "yaw_blind_floor_rad": yaw_blind_floor(config, split="roll_pitch"),
              "earth_sensor_bias_rad": list(earth), "tachometer_bias_N_m_s": list(tach),
              "tachometer_scale_error": list(scale), "bias_modes": modes}
    lines = [f"| floor {_HEADER}", "|---|---|---|---|---|",
             _row("no bias (yaw-blind floor)", result["yaw_blind_floor_rad"]),
             _row(f"earth sensor {earth} rad, tachometers {tach} N m s, scale {scale}", floor)]
    return "\n".join(lines + _bias_modes_text(modes)), result


def _bias_draw(args, config):
    """``--bias-draw``: ``(text, result)``."""
    earth, tach, scale = args.bias_draw
    if not (0.0 <= earth < np.inf and 0.0 <= tach < np.inf and 0.0 <= scale < 1.0):
        raise ValueError(f"--bias-draw {earth} {tach} {scale}: half-ranges must be finite and >= 0, "
                         "the scale error's < 1")
    result = bias_draw_floor(config, earth, tach, scale)
    result["bias_modes"] = [m.as_dict() for m in bias_modes(config)]
    lines = [f"| uniform draw: earth sensor +-{earth:.4g} rad, tachometers +-{tach:.4g} N m s, "
             f"scale +-{scale:.4g} {_HEADER}", "|---|---|---|---|---|",
             _row("no bias (yaw-blind floor)", yaw_blind_floor(config, split="roll_pitch")),
             _row("mean over the draw", result["expected_rad"]),
             _row("worst draw", result["worst_rad"])]
    return "\n".join(lines + _bias_modes_text(result["bias_modes"])), result


def _bias_from(args, config):
    """``--bias-from``: each episode's :func:`bias_floor` from the biases it
    drew, next to its max ``|angle|``: ``(text, result)``."""
    try:
        with open(args.bias_from) as f:
            episodes = json.load(f)["episodes"]
        rows = []
        for e in episodes:
            faults = e.get("faults") or {}
            if not any(key in faults for key in ("earth_sensor_bias", "tachometer_bias",
                                                 "tachometer_scale_error")):
                continue
            floor = bias_floor(config, faults.get("earth_sensor_bias", (0.0, 0.0)),
                               faults.get("tachometer_bias", (0.0, 0.0, 0.0)),
                               faults.get("tachometer_scale_error", (0.0, 0.0, 0.0)))
            rows.append({"controller": e["controller"], "seed": e["seed"], "faults": faults,
                         "bias_floor_rad": floor, "max_abs_rad": e["max_abs_rad"],
                         "terminated": e["terminated"]})
    except (OSError, KeyError, TypeError, json.JSONDecodeError) as err:
        raise ValueError(f"--bias-from {args.bias_from}: not the JSON of sat-attitude evaluate --json "
                         f"({type(err).__name__}: {err})") from None
    if not rows:
        raise ValueError(f"--bias-from {args.bias_from}: no episode drew a sensor bias")
    lines = ["| controller | seed | floor yaw, roll, pitch (rad) | max yaw, roll, pitch (rad) | "
             "worst axis / floor |", "|---|---|---|---|---|"]
    for r in rows:
        floor, got = r["bias_floor_rad"], r["max_abs_rad"]
        ratio = max(got.values()) / max(floor.values()) if max(floor.values()) > 0.0 else float("inf")
        r["worst_axis_ratio"] = None if r["terminated"] else ratio
        lines.append(f"| {r['controller']} | {r['seed']} | " + ", ".join(f"{floor[a]:.4g}" for a in _AXES)
                     + " | " + ", ".join(f"{got[a]:.4g}" for a in _AXES)
                     + f" | {'terminated' if r['terminated'] else f'{ratio:.3f}'} |")
    return "\n".join(lines), {"episodes": rows}


def _failed(args, config):
    """``--failed-wheel``: ``(text, result)``."""
    if args.failed_wheel not in FAILABLE_WHEELS:
        raise ValueError(f"--failed-wheel {args.failed_wheel}: must be 0 (the yaw wheel) or 1 (the roll "
                         "wheel); without the pitch wheel (2) the bias momentum is lost and the linear "
                         "model has no floor to give")
    result = failed_wheel_limits(config, args.failed_wheel)
    name = FAILABLE_WHEELS[args.failed_wheel]
    lines = [f"| {name} wheel ({args.failed_wheel}) failed, no coil torque {_HEADER}", "|---|---|---|---|---|"]
    for key, label in (("yaw_measured", "every state measured"),
                       ("yaw_blind", "without a yaw measurement")):
        part = result[key]
        lines.append(_row(label + ("" if part["exact"] else " (upper bound)"), part["floor"]))
    lines.append(_row("all wheels, without a yaw measurement (roll, pitch torques rejected)",
                      result["fault_free_yaw_blind_floor_rad"]))
    momentum = result["yaw_measured"]["remaining_wheel_momentum_N_m_s"]
    lines += ["", f"With every state measured the {FAILABLE_WHEELS[momentum['wheel']]} wheel holds "
                  f"{momentum['constant']:+.4g} N m s and swings {momentum['amplitude']:.4g} N m s at the "
                  "orbit rate; the steady state at the orbit rate exists (no resonance)."]
    return "\n".join(lines), result


def _check_finite(option, values):
    if values is not None and not all(np.isfinite(v) for v in values):
        raise ValueError(f"{option} {' '.join(map(str, values))}: must be finite numbers")


def run(args) -> int:
    """``sat-attitude limits``: print the limits of the configured satellite
    (``args.set``: overrides), or one of: the active-sensing bound or
    fragility table (``--sensing-bound`` / ``--fragility``), the floor with
    sensor biases (``--bias``, ``--tachometer-bias``,
    ``--tachometer-scale-error``), its mean and worst case over a draw
    (``--bias-draw``), each evaluated episode's (``--bias-from``), the
    floor with a failed wheel (``--failed-wheel``); optionally write the
    result as JSON."""
    try:
        given_bias = any(v is not None for v in (args.bias, args.tachometer_bias, args.tachometer_scale_error))
        modes = [name for name, on in (("--sensing-bound", args.sensing_bound), ("--fragility", args.fragility),
                                       ("--bias", given_bias), ("--bias-draw", args.bias_draw is not None),
                                       ("--bias-from", args.bias_from is not None),
                                       ("--failed-wheel", args.failed_wheel is not None)) if on]
        if len(modes) > 1:
            raise ValueError(f"{' and '.join(modes)} are separate runs: give one")
        if args.plot and not args.fragility:
            raise ValueError("--plot draws the --fragility table: give --fragility")
        for option in ("bias", "tachometer_bias", "tachometer_scale_error", "bias_draw"):
            _check_finite("--" + option.replace("_", "-"), getattr(args, option))
        config = SatelliteConfig.from_kwargs(**parse_overrides(args.set))
        if args.sensing_bound or args.fragility:
            text, result = _active_sensing(args, config)
        elif given_bias:
            text, result = _biases(args, config)
        elif args.bias_draw is not None:
            text, result = _bias_draw(args, config)
        elif args.bias_from is not None:
            text, result = _bias_from(args, config)
        elif args.failed_wheel is not None:
            text, result = _failed(args, config)
        else:
            result = limits(config)
            text = _format(result)
    except ValueError as e:
        print(f"sat-attitude limits: error: {e}", file=sys.stderr)
        return 2
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)
            f.write("\n")
    return 0


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``limits`` to the subparsers ``sub`` of a command line."""
    p = sub.add_parser("limits", help="what a controller can achieve: perfect-measurement and "
                                      "yaw-blind floors, unobservable disturbance modes, the floors with "
                                      "sensor biases or a failed wheel")
    p.add_argument("--json", metavar="PATH", type=output_file, help="write the result as JSON")
    p.add_argument("--set", metavar="FIELD=VALUE", action="append", default=[],
                   help="override a SatelliteConfig field, e.g. --set bias_momentum=15.5 (repeatable)")
    p.add_argument("--sensing-bound", action="store_true",
                   help="the Cramer-Rao bound of yaw measured with a coil dither and the exact field, by "
                        "dither amplitude, period and coil")
    p.add_argument("--fragility", action="store_true",
                   help="max |yaw| over one paper day of lqg-dither and lqg against the onboard field-model "
                        "error (strength, inclination)")
    p.add_argument("--seed", type=int, default=0, help="--fragility: evaluation seed (default 0)")
    p.add_argument("--plot", metavar="PNG", type=output_file, help="--fragility: draw the table as a PNG")
    p.add_argument("--bias", nargs=2, type=float, metavar=("ROLL_RAD", "PITCH_RAD"),
                   help="the bias floor with this earth-sensor bias, rad (reading = true + bias; write a "
                        "negative value as -0.0005, not -5e-4; 0 when only the tachometer options are given)")
    p.add_argument("--tachometer-bias", nargs=3, type=float, metavar=("B1", "B2", "B3"),
                   help="the bias floor with these tachometer biases of wheels 1-3, N m s (0 if not given)")
    p.add_argument("--tachometer-scale-error", nargs=3, type=float, metavar=("S1", "S2", "S3"),
                   help="the bias floor with these tachometer scale errors, reading = (1 + s) h + b "
                        "(0 if not given)")
    p.add_argument("--bias-draw", nargs=3, type=float, metavar=("EARTH_RAD", "TACH_NMS", "SCALE"),
                   help="mean and worst bias floor over a uniform per-episode draw with these half-ranges "
                        "(the biased_sensors scenario: 0.000872665 0.02 0.01)")
    p.add_argument("--bias-from", metavar="JSON",
                   help="each episode's bias floor, from the biases it drew, next to its max |angle|: the "
                        "--json of sat-attitude evaluate (e.g. on biased_sensors)")
    p.add_argument("--failed-wheel", type=int, metavar="K",
                   help="the floors with wheel K failed and no coil torque: 0 the yaw wheel, 1 the roll wheel")
    p.set_defaults(func=run)
    return p
