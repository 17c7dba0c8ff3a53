"""``render_mode="rgb_array"``: a strip chart of the recent history.

Needs matplotlib (the ``plot`` extra); imported only when rendering.
"""

from __future__ import annotations

import numpy as np
from gymnasium.error import DependencyNotInstalled

from .config import SatelliteConfig

__all__ = ["strip_chart"]


def strip_chart(history, config: SatelliteConfig, size=(800, 600)) -> np.ndarray:
    """RGB image ``(height, width, 3)`` uint8 of the recent true and measured
    angles (mrad) and the wheel momenta about nominal (N m s) against time
    (orbits).  ``history`` holds ``(time, (yaw, roll, pitch), (roll_m,
    pitch_m), wheel_momentum)`` tuples."""
    try:
        import matplotlib

        matplotlib.use("Agg", force=False)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as e:
        raise DependencyNotInstalled(
            'matplotlib is not installed: run `pip install "sat-attitude-env[plot]"`'
        ) from e
    fig = Figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax_angle, ax_wheel = fig.subplots(2, 1, sharex=True)
    if history:
        t = np.array([row[0] for row in history]) / config.orbit_period
        true = np.array([row[1] for row in history]) * 1e3
        meas = np.array([row[2] for row in history], dtype=float) * 1e3
        wheel = np.array([row[3] for row in history]) - np.array(config.nominal_wheel_momentum)
        for k, (name, colour) in enumerate((("yaw", "C0"), ("roll", "C1"), ("pitch", "C2"))):
            ax_angle.plot(t, true[:, k], colour, label=f"{name} (true)")
        ax_angle.plot(t, meas[:, 0], "C1", alpha=0.3, lw=0.5, label="roll (measured)")
        ax_angle.plot(t, meas[:, 1], "C2", alpha=0.3, lw=0.5, label="pitch (measured)")
        for k in range(3):
            ax_wheel.plot(t, wheel[:, k], f"C{k}", label=f"h{k + 1} - nominal")
        ax_angle.legend(loc="upper left", fontsize=7, ncol=3)
        ax_wheel.legend(loc="upper left", fontsize=7, ncol=3)
    ax_angle.set_ylabel("angle [mrad]")
    ax_wheel.set_ylabel("wheel momentum [N m s]")
    ax_wheel.set_xlabel("time [orbits]")
    ax_angle.grid(alpha=0.3)
    ax_wheel.grid(alpha=0.3)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
