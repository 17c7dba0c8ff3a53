"""Active magnetic sensing: how well the coils can measure yaw, and how much
that depends on the onboard field model (docs/physics.md §8).

* :func:`yaw_information_bound`: the Cramér–Rao bound of the yaw estimate
  with exact field knowledge, as a function of the dither's amplitude,
  period and coil: the covariance of the Kalman filter of the linear
  time-varying model of :class:`~baselines.lqg_dither.LQGDitherBaseline`
  (plant, bilinear coil term of the dither, constant and orbit-rate torque
  on every axis), with no process noise.  For a linear Gaussian model that
  covariance is the posterior covariance, the Bayesian Cramér–Rao bound:
  no estimator using the same prior does better.
* :func:`fragility`: max |yaw| over a simulated day of ``lqg-dither`` and
  ``lqg`` when the onboard field model is off by a known amount (strength
  or inclination), the truth the configured dipole.

``sat-attitude limits --fragility`` and ``--sensing-bound`` print them
(:mod:`baselines.limits`).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.field import dipole_field
from sat_attitude_env.scenarios import ONE_DAY_ORBITS

from .lqg_dither import LQGDitherBaseline, bilinear_coil_matrix, dither_dipole

__all__ = ["yaw_information_bound", "fragility", "plot_fragility", "FRAGILITY_ERRORS", "format_bound",
           "format_fragility"]

#: The onboard field-model errors of the fragility table: (label, strength
#: factor, inclination offset in degrees).
FRAGILITY_ERRORS = (
    ("exact", 1.0, 0.0),
    ("strength +0.01 %", 1.0001, 0.0), ("strength +0.1 %", 1.001, 0.0), ("strength +1 %", 1.01, 0.0),
    ("inclination +0.01 deg", 1.0, 0.01), ("inclination +0.1 deg", 1.0, 0.1), ("inclination +1 deg", 1.0, 1.0),
)


def yaw_information_bound(config: Optional[SatelliteConfig] = None, amplitudes: Sequence[float] = (5.0, 25.0),
                          periods: Sequence[float] = (300.0, 1000.0, 2000.0, 4000.0),
                          axes: Sequence[int] = (0, 1, 2), orbits: Sequence[float] = (1.0, ONE_DAY_ORBITS)) -> list:
    """The yaw Cramér–Rao bound with the exact field for each dither
    (``amplitudes`` A m^2 x ``periods`` s x coil ``axes``), plus no dither.

    The model is the filter model of :class:`LQGDitherBaseline` at the
    nominal wheel momenta, the coils carrying the dither alone (the
    momentum removal's dipole is small and left out), the earth sensor's
    noise on roll and pitch every control period, no process noise, the
    controller's prior (attitude and rate from the initial ranges, each
    disturbance state 3x the largest configured coefficient).  Returns one
    dict per dither: ``amplitude``, ``period_s``, ``axis``, and
    ``yaw_sigma_rad`` at each of ``orbits`` (a list).
    """
    cfg = SatelliteConfig() if config is None else config
    model = LQGDitherBaseline(cfg)
    cases = [(0.0, 0.0, 0)] + [(float(a), float(p), int(k)) for k in axes for a in amplitudes for p in periods]
    n = len(cases)
    dt = cfg.control_period
    marks = sorted({max(1, int(round(o * cfg.orbit_period / dt))) for o in orbits})
    h = np.tile(np.array(cfg.nominal_wheel_momentum), (n, 1))
    p = np.broadcast_to(model._p0, (n, 15, 15)).copy()
    r = cfg.earth_sensor_sigma**2
    inc = math.radians(cfg.inclination_deg)
    strength = cfg.earth_magnetic_moment / cfg.orbit_radius**3
    amp = np.array([c[0] for c in cases])
    period = np.array([c[1] if c[1] > 0 else 1.0 for c in cases])
    axis = np.array([c[2] for c in cases])
    out = {}
    f = None
    for k in range(marks[-1] + 1):
        if f is not None:
            p = f @ p @ f.transpose(0, 2, 1)
        # Measurement update of roll and pitch (Joseph form).
        s = p[:, 1:3, 1:3] + r * np.eye(2)
        gain = np.linalg.solve(s, p[:, 1:3, :]).transpose(0, 2, 1)
        ikh = np.eye(15)[None].repeat(n, 0)
        ikh[:, :, 1:3] -= gain
        p = ikh @ p @ ikh.transpose(0, 2, 1) + r * gain @ gain.transpose(0, 2, 1)
        p = 0.5 * (p + p.transpose(0, 2, 1))
        if k in marks:
            out[k] = np.sqrt(p[:, 0, 0])
        t = k * dt
        u = cfg.orbit_rate * t
        b_o = np.array(dipole_field(strength, math.sin(inc), math.cos(inc), math.cos(u), math.sin(u)))
        m = np.zeros((n, 3))
        m[np.arange(n), axis] = dither_dipole(t, 1.0, period) * amp
        f, _ = model.discrete_model(model.continuous_model(h, bilinear_coil_matrix(m, b_o[None])))
    return [dict(amplitude=c[0], period_s=c[1], axis=c[2], yaw_sigma_rad=[float(out[m][i]) for m in marks],
                 orbits=[m * dt / cfg.orbit_period for m in marks]) for i, c in enumerate(cases)]


def format_bound(rows: list) -> str:
    """:func:`yaw_information_bound` as a markdown table."""
    orbits = rows[0]["orbits"]
    lines = ["| dither coil | amplitude (A m²) | period (s) | "
             + " | ".join(f"yaw CRB after {o:.3g} orbits (rad)" for o in orbits) + " |",
             "|---|---|---|" + "---|" * len(orbits)]
    for row in rows:
        coil = "none" if row["amplitude"] == 0.0 else f"m{row['axis'] + 1}"
        amp = "-" if row["amplitude"] == 0.0 else f"{row['amplitude']:g}"
        period = "-" if row["amplitude"] == 0.0 else f"{row['period_s']:g}"
        lines.append(f"| {coil} | {amp} | {period} | " + " | ".join(f"{v:.3g}" for v in row["yaw_sigma_rad"]) + " |")
    return "\n".join(lines)


def fragility(seed: int = 0, orbits: float = ONE_DAY_ORBITS, errors=FRAGILITY_ERRORS, scenario: str = "paper",
              progress=None) -> list:
    """Max |yaw| (rad, after the first orbit) of ``lqg-dither`` and ``lqg``
    on ``scenario`` (seed ``seed``) with each onboard field-model error of
    ``errors`` (``(label, strength factor, inclination offset deg)``).
    The simulated field is the scenario's; only the controllers' model is
    off.  The dither controllers of all errors fly in one batch (one
    satellite each, the same seed), the LQGs side by side in another.
    Returns one dict per error: ``label``, ``strength_factor``,
    ``inclination_offset_deg``, and per controller its ``max_yaw_rad``,
    ``max_abs_rad`` (yaw, roll, pitch) and ``terminated``."""
    from sat_attitude_env.evaluation import evaluate, evaluate_many
    from sat_attitude_env.scenarios import get_scenario

    from .lqg import LQGBaseline

    nominal = get_scenario(scenario).nominal
    table = np.array([(e[1], e[2]) for e in errors], dtype=float)
    seeds = [int(seed)] * len(errors)
    dither = evaluate(LQGDitherBaseline(nominal, field_error=table), scenario, seeds=seeds, orbits=orbits,
                      progress=progress)
    lqgs = [LQGBaseline(nominal.replace(earth_magnetic_moment=nominal.earth_magnetic_moment * s,
                                        inclination_deg=nominal.inclination_deg + d)) for s, d in table]
    lqg = [r[0] for r in evaluate_many(lqgs, scenario, seeds=[int(seed)], orbits=orbits)]
    rows = []
    for (label, s, d), a, b in zip(errors, dither, lqg):
        rows.append(dict(label=label, strength_factor=float(s), inclination_offset_deg=float(d),
                         **{name: dict(max_yaw_rad=r.max_abs_rad["yaw"], max_abs_rad=dict(r.max_abs_rad),
                                       terminated=bool(r.terminated))
                            for name, r in (("lqg-dither", a), ("lqg", b))}))
    return rows


def format_fragility(rows: list) -> str:
    """:func:`fragility` as a markdown table."""
    lines = ["| onboard field model | lqg-dither max yaw (rad) | lqg max yaw (rad) |", "|---|---|---|"]
    for row in rows:
        cells = []
        for name in ("lqg-dither", "lqg"):
            r = row[name]
            cells.append(f"{r['max_yaw_rad']:.3g}" + (" (terminated)" if r["terminated"] else ""))
        lines.append(f"| {row['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_fragility(rows: list, path: str, floor: Optional[float] = None) -> None:
    """Max |yaw| against the onboard field-model error, both kinds, both
    controllers, log-log, the exact model's value dotted and the yaw-blind
    ``floor`` (rad; default the paper satellite's) dashed; PNG."""
    import matplotlib

    from .limits import yaw_blind_floor

    if floor is None:
        floor = yaw_blind_floor(SatelliteConfig())["yaw"]

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    exact = next(r for r in rows if r["strength_factor"] == 1.0 and r["inclination_offset_deg"] == 0.0)
    for ax, key, xlabel, scale in ((axes[0], "strength_factor", "onboard dipole strength error (%)", 100.0),
                                   (axes[1], "inclination_offset_deg", "onboard inclination error (deg)", 1.0)):
        chosen = sorted((r for r in rows if r is not exact and (
            (key == "strength_factor" and r["inclination_offset_deg"] == 0.0)
            or (key == "inclination_offset_deg" and r["strength_factor"] == 1.0))),
            key=lambda r: abs(r[key] - (1.0 if key == "strength_factor" else 0.0)))
        x = [abs(r[key] - (1.0 if key == "strength_factor" else 0.0)) * scale for r in chosen]
        for name, style in (("lqg-dither", "o-"), ("lqg", "s--")):
            ax.loglog(x, [r[name]["max_yaw_rad"] for r in chosen], style, label=name)
            ax.axhline(exact[name]["max_yaw_rad"], color="C0" if name == "lqg-dither" else "C1", lw=0.8, ls=":")
        ax.axhline(floor, color="0.4", lw=1.0, ls="--")
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", lw=0.3)
    axes[0].set_ylabel("max |yaw| over the day (rad)")
    axes[0].legend(title="dotted: exact field model\ndashed: yaw-blind LTI floor", fontsize=8, title_fontsize=8)
    fig.suptitle("Active magnetic sensing needs the field: paper scenario, seed 0", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
