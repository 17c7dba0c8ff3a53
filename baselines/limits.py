"""What a controller can achieve against the configured disturbance: floors
from the linear model of docs/physics.md §4, augmented with constant and
orbit-rate disturbance states, for any
:class:`~sat_attitude_env.config.SatelliteConfig`: :func:`perfect_yaw_floor`
(the paper's loop, every state measured), :func:`unobservable_modes` (what
roll, pitch and the wheel momenta cannot see) and :func:`yaw_blind_floor`
(the best any yaw-blind LTI controller can guarantee).  The model and the
argument are in docs/limits.md.  ``sat-attitude limits`` prints
:func:`limits` (:func:`add_parser`); with ``--sensing-bound`` or
``--fragility`` it prints what the coils can do as a yaw sensor instead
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
    """``z_dot = a z``, ``y = c z`` (module docstring), with labels.

    ``a`` (18, 18) in 1/s, ``c`` (5, 18); ``state_names`` and
    ``output_names`` label the rows and columns.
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
    if split == "orthogonal":
        coeff, *_ = np.linalg.lstsq(basis[_DIST0:], target, rcond=None)
    else:
        # The unobservable element with the disturbance's yaw coefficients;
        # the rest is roll and pitch torque.
        yaw_rows = basis[_DIST0:_DIST0 + 3]
        if np.linalg.matrix_rank(yaw_rows) < basis.shape[1]:
            raise ValueError("split='roll_pitch': an unobservable direction carries no yaw torque; "
                             "the split along roll and pitch torques is not defined for this satellite")
        coeff, *_ = np.linalg.lstsq(yaw_rows, target[:3], rcond=None)
    # The motion from basis @ coeff: the constant modes' part stays put, the
    # orbit-rate part swings; the max of their sum is the sum of the maxima.
    floor = np.zeros(3)
    for kind in ("constant", "orbit"):
        cols = [i for i, ph in enumerate(phases) if (ph == "constant") == (kind == "constant")]
        if cols:
            floor += _attitude_amplitude(model, basis[:, cols] @ coeff[cols],
                                         "constant" if kind == "constant" else "cos")
    # Roll and pitch are measured, so the unobservable motion leaves them at
    # rest, and a disturbance with no unobservable part moves nothing: what
    # is left is rounding, ~1e-16 of the motion the largest coefficient
    # would cause in the most sensitive mode.
    unit = max(_attitude_amplitude(model, basis[:, i] / np.abs(basis[_DIST0:, i]).max(), ph).max()
               for i, ph in enumerate(phases))
    return dict(zip(_AXES, _clean(floor, unit * np.abs(target).max())))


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


def run(args) -> int:
    """``sat-attitude limits``: print the limits of the configured satellite
    (``args.set``: overrides), or with ``--sensing-bound`` / ``--fragility``
    the active-sensing bound or fragility table; optionally write the
    result as JSON."""
    try:
        if args.sensing_bound and args.fragility:
            raise ValueError("--sensing-bound and --fragility are separate runs: give one")
        if args.plot and not args.fragility:
            raise ValueError("--plot draws the --fragility table: give --fragility")
        config = SatelliteConfig.from_kwargs(**parse_overrides(args.set))
        if args.sensing_bound or args.fragility:
            text, result = _active_sensing(args, config)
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
                                      "yaw-blind floors, unobservable disturbance modes")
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
    p.set_defaults(func=run)
    return p
