"""Validation of the simulator against Basilisk (``bsk`` 2.12.1, the optional
``validation`` extra; skipped without it).

The same satellite, from the same large-angle initial state, is flown for one
orbit (6959 s) in both engines: gravity gradient, the 12 N m s bias wheel,
commanded torques on all three wheels (a pitch PD on the true attitude plus
slow sinusoids), an external body torque, and the magnetic torque of three
coils in the geomagnetic field.  The project is driven through its public
Gymnasium API only; the torques it applied (``info["wheel_torque"]``,
``info["dipole"]``) are replayed in Basilisk.

How the two engines map onto each other:

* Frames.  Basilisk's Hill frame (radial, along-track, orbit normal) is the
  project's orbit frame ``o``; both use passive direction-cosine matrices, so
  ``C_bo = [BN][HN]^T``.  The attitude angles are read from ``C_bo`` with the
  project's convention ``C_bo = R1(yaw) R2(roll) R3(pitch)``.
* Orbit.  Point-mass Earth with the project's ``mu = 3.986004418e14``; the
  circular orbit of radius ``a = (mu / Omega^2)^(1/3)`` starts at the ascending
  node, ``r0 = a (1, 0, 0)``, ``v0 = V (0, cos i, sin i)``, so Basilisk's
  inertial frame is the project's (node at right ascension 0).
* Body rate.  The project's ``body_rate`` option is relative to the orbit
  frame; Basilisk starts at ``omega_BN = omega_bo + C_bo (0, 0, Omega)``.
* Wheels.  Basilisk's balanced wheels add no inertia of their own: the hub
  gets the project's inertia plus ``Js I`` (``Js`` the wheel spin inertia),
  each wheel starts at ``Omega_w = h / Js - omega . g_s`` and the project's
  wheel momentum is Basilisk's ``Js (Omega_w + omega . g_s)``.  The motor
  torque is the project's ``h_dot``.
* External torque.  The project's disturbance ``a0 + a1 cos(Omega t) +
  a2 sin(Omega t)`` (body frame) goes into ``ExtForceTorque`` through its
  command message, written at every Basilisk step with the value at the
  step's start.
* Field.  Basilisk's centred dipole is ``B = (R/r)^3 (3 r^ (r^ . c) - c)``
  with ``c = (g11, h11, g10)`` in the Earth-fixed frame.  The project's
  dipole of moment ``-M_e d`` (``d`` the unit dipole axis, pointing north) is
  ``c = -(M_e / R^3) d``: ``g10 = -M_e / R^3`` for the non-tilted
  ``"dipole"``; ``g11 = -(M_e / R^3) sin(tilt)``, ``h11 = 0``,
  ``g10 = -(M_e / R^3) cos(tilt)`` for ``"tilted_dipole"``, with Greenwich at
  right ascension 0 at t = 0 and the Earth-fixed frame
  ``[PN] = R3(omega_E t)`` written to the planet message at every Basilisk
  step.  ``R`` is arbitrary (6371.2 km here): it cancels.
* Coils.  ``MtbEffector`` with ``Gt = I`` (three rods along the body axes)
  gives ``m x B_b``, the project's coil torque.

What differs, and how the comparison handles it: Basilisk holds every input
message over an integration step (the field module runs once per step, from
the state at the step's start), while the project evaluates the field and the
disturbance at every RK4 stage.  That hold is a first-order error in the
Basilisk step ``h`` (it lags the held inputs by about ``h/2``): with ~3 A m^2
of dipole and the paper's cos/sin disturbance terms it moves the attitude by
3e-4 rad over the orbit at ``h = 1/2 s``, and exactly half that at each
halving of ``h``.  No Basilisk module can re-evaluate a message at the RK4
stages, and the project's public API cannot hold its field, so the magnetic
and periodic-torque cases run Basilisk at ``h = 1/2, 1/4, 1/8 s`` and compare
the project (RK4 at 1 s) with the Richardson extrapolation of those three
runs to ``h -> 0``, ``(8 x(h/4) - 6 x(h/2) + x(h)) / 3``, which removes the
first- and second-order terms of the hold.  Measured: 4.5e-10 rad, which is
the project's own RK4 error at 1 s (the project at 1/8 s with the same
torques meets the extrapolation within 7e-12 rad).  Inputs that do not vary
over a step are compared directly at ``h = 1 s`` in both engines (1.3e-12
rad, 4e-14 N m s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("Basilisk")

import gymnasium as gym  # noqa: E402
from Basilisk.architecture import messaging  # noqa: E402
from Basilisk.simulation import (  # noqa: E402
    GravityGradientEffector,
    MtbEffector,
    extForceTorque,
    gravityEffector,
    magneticFieldCenteredDipole,
    reactionWheelStateEffector,
    spacecraft,
)
from Basilisk.utilities import (  # noqa: E402
    RigidBodyKinematics,
    SimulationBaseClass,
    macros,
    simIncludeRW,
)

import sat_attitude_env  # noqa: E402,F401  (registers the environments)
from sat_attitude_env.config import EARTH_MU, EARTH_ROTATION_RATE, SatelliteConfig  # noqa: E402

ENV_ID = "sat_attitude_env/EarthPointing-v0"
#: Basilisk's field reference radius, m (any value: it cancels in c).
FIELD_RADIUS = 6371.2e3
#: Wheel spin inertia in Basilisk, kg m^2 (any value: it cancels in h).
WHEEL_INERTIA = 0.1
#: One orbit of the paper's satellite at the 1 s control period.
STEPS = 6959
INITIAL = {"attitude": (0.3, -0.2, 0.4), "body_rate": (1e-4, -2e-4, 3e-4),
           "wheel_momentum": (0.5, -0.3, 12.2)}
ATTITUDE_TOLERANCE = 1e-9  # rad
MOMENTUM_TOLERANCE = 1e-9  # N m s


def _r1(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def _r2(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _r3(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def _dcm(angles):
    """``C_bo`` of (yaw, roll, pitch), rad: ``R1(yaw) R2(roll) R3(pitch)``."""
    return _r1(angles[0]) @ _r2(angles[1]) @ _r3(angles[2])


def _angles(c):
    """(yaw, roll, pitch), rad, of ``C_bo``."""
    return np.array([math.atan2(c[1, 2], c[2, 2]), -math.asin(c[0, 2]), math.atan2(c[0, 1], c[0, 0])])


def _action(k, info, cfg):
    """Normalised action of step ``k``: a pitch PD on the true attitude (the
    pitch axis is gravity-gradient unstable) plus slow sinusoids on every
    wheel and coil, so every actuator works throughout the orbit."""
    t = float(k)
    pitch_pd = 0.02 * info["attitude"][2] + 2.8 * info["body_rate"][2]  # N m: wheel torque, body feels -it
    wheels = np.array([3e-4 * math.sin(t / 300.0),
                       2e-4 * math.cos(t / 500.0 + 1.0),
                       4e-4 * math.sin(t / 700.0 + 2.0) + pitch_pd])
    coils = np.array([0.1 * math.sin(t / 400.0 + 0.5), 0.1 * math.cos(t / 350.0), 0.1 * math.sin(t / 600.0 + 1.5)])
    return np.concatenate([np.clip(wheels / cfg.max_wheel_torque, -1.0, 1.0), coils])


def _run_project(fields, coils):
    """One orbit in the project.  Returns the attitude and wheel momentum at
    every control instant, the orbit-frame field (T), and the applied wheel
    torque and dipole of every step (to replay in Basilisk)."""
    env = gym.make(ENV_ID, **fields)
    cfg = env.unwrapped.config
    _, info = env.reset(seed=0, options=INITIAL)
    attitude, momentum, field, applied = [info["attitude"]], [info["wheel_momentum"]], [], []
    for k in range(STEPS):
        c_bo = _dcm(info["attitude"])
        field.append(c_bo.T @ info["magnetic_field"])
        action = _action(k, info, cfg)
        if not coils:
            action[3:] = 0.0
        _, _, terminated, _, info = env.step(action)
        assert not terminated, f"the project's run ended at step {k}"
        attitude.append(info["attitude"])
        momentum.append(info["wheel_momentum"])
        applied.append(np.concatenate([info["wheel_torque"], info["dipole"]]))
    env.close()
    return np.array(attitude), np.array(momentum), np.array(field), np.array(applied), cfg


def _replay_project(fields, applied, substeps):
    """The project's attitude when flying the torques ``applied`` (as
    recorded by :func:`_run_project`) with ``substeps`` RK4 steps per second."""
    env = gym.make(ENV_ID, **fields, substeps=substeps)
    cfg = env.unwrapped.config
    _, info = env.reset(seed=0, options=INITIAL)
    attitude = [info["attitude"]]
    for torque_dipole in applied:
        _, _, terminated, _, info = env.step(np.concatenate(
            [torque_dipole[:3] / cfg.max_wheel_torque, torque_dipole[3:] / cfg.max_dipole]))
        assert not terminated
        attitude.append(info["attitude"])
    env.close()
    return np.array(attitude)


class _Basilisk:
    """The project's satellite in Basilisk (module docstring: the mapping)."""

    def __init__(self, cfg: SatelliteConfig, substeps: int, coils: bool):
        self.cfg, self.h = cfg, 1.0 / substeps
        self.substeps = substeps
        inc = math.radians(cfg.inclination_deg)
        omega, a = cfg.orbit_rate, cfg.orbit_radius
        speed = math.sqrt(EARTH_MU / a)
        self.sim = SimulationBaseClass.SimBaseClass()
        process = self.sim.CreateNewProcess("process")
        process.addTask(self.sim.CreateNewTask("task", macros.sec2nano(self.h)))

        sc = self.sc = spacecraft.Spacecraft()
        sc.ModelTag = "satellite"
        sc.hub.mHub = 500.0  # the translational mass plays no role here
        sc.hub.IHubPntBc_B = np.diag(np.array(cfg.inertia) + WHEEL_INERTIA).tolist()
        hn = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(inc), math.sin(inc)], [0.0, -math.sin(inc), math.cos(inc)]])
        c_bo = _dcm(INITIAL["attitude"])
        w = np.array(INITIAL["body_rate"]) + c_bo @ np.array([0.0, 0.0, omega])
        sc.hub.r_CN_NInit = [[a], [0.0], [0.0]]
        sc.hub.v_CN_NInit = [[0.0], [speed * math.cos(inc)], [speed * math.sin(inc)]]
        sc.hub.sigma_BNInit = RigidBodyKinematics.C2MRP(c_bo @ hn).reshape(3, 1).tolist()
        sc.hub.omega_BN_BInit = w.reshape(3, 1).tolist()

        # The point-mass Earth, built directly: Basilisk's gravity-body factory
        # module probes a web server for support data when it is imported.
        earth = gravityEffector.GravBodyData()
        earth.planetName = "earth_planet_data"
        earth.mu = EARTH_MU
        earth.isCentralBody = True
        sc.gravField.setGravBodies(gravityEffector.GravBodyVector([earth]))
        gg = GravityGradientEffector.GravityGradientEffector()
        # Basilisk objects are used by reference from C++: keep them alive.
        self._keep = [earth, gg]
        gg.ModelTag = "gravityGradient"
        gg.addPlanetName(earth.planetName)
        sc.addDynamicEffector(gg)

        wheels = simIncludeRW.rwFactory()
        for i in range(3):
            axis = np.eye(3)[i]
            rw = wheels.create("custom", axis, Js=WHEEL_INERTIA, RWModel=messaging.BalancedWheels,
                               useMaxTorque=False)
            rw.Omega = INITIAL["wheel_momentum"][i] / WHEEL_INERTIA - w @ axis
        self._keep.append(wheels)
        self.rw = reactionWheelStateEffector.ReactionWheelStateEffector()
        self.rw.ModelTag = "wheels"
        wheels.addToSpacecraft("wheels", self.rw, sc)
        self.rw_cmd, self.rw_payload = messaging.ArrayMotorTorqueMsg(), messaging.ArrayMotorTorqueMsgPayload()
        self.rw.rwMotorCmdInMsg.subscribeTo(self.rw_cmd)

        self.ext = extForceTorque.ExtForceTorque()
        self.ext.ModelTag = "disturbance"
        self.ext_cmd, self.ext_payload = messaging.CmdTorqueBodyMsg(), messaging.CmdTorqueBodyMsgPayload()
        self.ext.cmdTorqueInMsg.subscribeTo(self.ext_cmd)
        sc.addDynamicEffector(self.ext)

        # Modules that read input messages run before the spacecraft
        # integrates (higher priority first), so a step from t uses the inputs
        # written for t and the field of the state at t.
        self.sim.AddModelToTask("task", self.ext, 300)
        self.sim.AddModelToTask("task", self.rw, 250)
        self.mag = None
        if coils:
            mag = self.mag = magneticFieldCenteredDipole.MagneticFieldCenteredDipole()
            mag.ModelTag = "centredDipole"
            b0 = cfg.earth_magnetic_moment / FIELD_RADIUS**3
            tilt = math.radians(cfg.dipole_tilt_deg) if cfg.magnetic_field == "tilted_dipole" else 0.0
            mag.g10, mag.g11, mag.h11 = -b0 * math.cos(tilt), -b0 * math.sin(tilt), 0.0
            mag.planetRadius = FIELD_RADIUS
            mag.addSpacecraftToModel(sc.scStateOutMsg)
            self.planet, self.planet_payload = messaging.SpicePlanetStateMsg(), messaging.SpicePlanetStateMsgPayload()
            self.planet_payload.PlanetName = earth.planetName
            mag.planetPosInMsg.subscribeTo(self.planet)
            mtb = self.mtb = MtbEffector.MtbEffector()
            mtb.ModelTag = "coils"
            params = messaging.MTBArrayConfigMsgPayload()
            params.numMTB = 3
            params.GtMatrix_B = np.eye(3).flatten().tolist()
            params.maxMtbDipoles = [10.0 * cfg.max_dipole] * 3  # the project has already saturated them
            self.mtb_params = messaging.MTBArrayConfigMsg().write(params)
            mtb.mtbParamsInMsg.subscribeTo(self.mtb_params)
            self.mtb_cmd, self.mtb_payload = messaging.MTBCmdMsg(), messaging.MTBCmdMsgPayload()
            mtb.mtbCmdInMsg.subscribeTo(self.mtb_cmd)
            mtb.magInMsg.subscribeTo(mag.envOutMsgs[0])
            sc.addDynamicEffector(mtb)
            self.sim.AddModelToTask("task", mag, 200)
            self.sim.AddModelToTask("task", mtb, 50)
        self.sim.AddModelToTask("task", sc, 100)

    def _write_inputs(self, t, applied):
        cfg = self.cfg
        ns = macros.sec2nano(t)
        self.rw_payload.motorTorque = [float(v) for v in applied[:3]]
        self.rw_cmd.write(self.rw_payload, ns)
        u = cfg.orbit_rate * t
        torque = (np.array(cfg.disturbance_a0) + np.array(cfg.disturbance_a1) * math.cos(u)
                  + np.array(cfg.disturbance_a2) * math.sin(u)) * cfg.disturbance_scale
        self.ext_payload.torqueRequestBody = torque.tolist() if cfg.disturbance else [0.0, 0.0, 0.0]
        self.ext_cmd.write(self.ext_payload, ns)
        if self.mag is not None:
            self.planet_payload.J20002Pfix = _r3(EARTH_ROTATION_RATE * t).tolist()
            self.planet.write(self.planet_payload, ns)
            self.mtb_payload.mtbDipoleCmds = [float(v) for v in applied[3:]]
            self.mtb_cmd.write(self.mtb_payload, ns)

    def _state(self):
        s = self.sc.scStateOutMsg.read()
        r, v = np.array(s.r_BN_N), np.array(s.v_BN_N)
        o1 = r / np.linalg.norm(r)
        o3 = np.cross(r, v)
        o3 /= np.linalg.norm(o3)
        hn = np.array([o1, np.cross(o3, o1), o3])
        bn = RigidBodyKinematics.MRP2C(np.array(s.sigma_BN))
        w = np.array(s.omega_BN_B)
        speeds = np.array(self.rw.rwSpeedOutMsg.read().wheelSpeeds[:3])
        return _angles(bn @ hn.T), WHEEL_INERTIA * (speeds + w), hn

    def run(self, applied):
        """Fly ``applied`` (per control step: wheel torque N m, dipole A m^2).
        Returns attitude and wheel momentum at every control instant, and the
        orbit-frame field (T) the field module computed at each instant."""
        self._write_inputs(0.0, applied[0])
        self.sim.InitializeSimulation()
        self.sim.ConfigureStopTime(0)
        self.sim.ExecuteSimulation()
        attitude, momentum, hn = self._state()
        attitudes, momenta, field = [attitude], [momentum], []
        for k in range(STEPS):
            for j in range(self.substeps):
                t = k + j * self.h
                self._write_inputs(t, applied[k])
                self.sim.ConfigureStopTime(macros.sec2nano(t + self.h))
                self.sim.ExecuteSimulation()
                if j == 0 and self.mag is not None:
                    # Computed at this step's start, from the state at t = k.
                    field.append(hn @ np.array(self.mag.envOutMsgs[0].read().magField_N))
                    hn = None
            attitude, momentum, hn = self._state()
            attitudes.append(attitude)
            momenta.append(momentum)
        return np.array(attitudes), np.array(momenta), np.array(field)


def _report(name, value, unit):
    print(f"{name}: {value:.3e} {unit}")


def test_equal_steps_gravity_gradient_wheels_constant_torque():
    """RK4 at 1 s in both engines, inputs constant over each step: gravity
    gradient, bias wheel, commanded wheel torques, a constant body torque."""
    fields = dict(earth_sensor_sigma=0.0, attitude_limit=1.5, episode_orbits=1.0, magnetic_field=None,
                  disturbance_a1=(0.0, 0.0, 0.0), disturbance_a2=(0.0, 0.0, 0.0))
    attitude, momentum, _, applied, cfg = _run_project(fields, coils=False)
    b_attitude, b_momentum, _ = _Basilisk(cfg, substeps=1, coils=False).run(applied)
    d_att, d_mom = np.abs(attitude - b_attitude).max(), np.abs(momentum - b_momentum).max()
    _report("max attitude difference", d_att, "rad")
    _report("max wheel momentum difference", d_mom, "N m s")
    assert np.abs(attitude).max() > 0.3  # a large-angle case
    assert d_att < ATTITUDE_TOLERANCE
    assert d_mom < MOMENTUM_TOLERANCE


@pytest.mark.parametrize("field_model", ["dipole", "tilted_dipole"])
def test_coils_field_and_periodic_torque(field_model):
    """Everything on, with the field and the cos/sin disturbance terms, which
    Basilisk holds over its step: the project at 1 s against Basilisk
    extrapolated to a zero step from h = 1/2, 1/4, 1/8 s."""
    fields = dict(earth_sensor_sigma=0.0, attitude_limit=1.5, episode_orbits=1.0, magnetic_field=field_model)
    attitude, momentum, field, applied, cfg = _run_project(fields, coils=True)
    runs = {n: _Basilisk(cfg, substeps=n, coils=True).run(applied) for n in (2, 4, 8)}

    # The field: Basilisk's centred dipole against the project's, orbit frame.
    b_field = runs[8][2]
    relative = np.linalg.norm(field - b_field, axis=1) / np.linalg.norm(field, axis=1)
    _report("max relative field difference", relative.max(), "")
    assert relative.max() < 1e-12
    # The wheels integrate the held torque exactly in both engines, whatever h.
    d_mom = max(np.abs(momentum - b_momentum).max() for _, b_momentum, _ in runs.values())
    _report("max wheel momentum difference, any h", d_mom, "N m s")
    assert d_mom < MOMENTUM_TOLERANCE

    # The hold is first order in h: each halving halves the difference.
    raw = {n: np.abs(attitude - runs[n][0]).max() for n in runs}
    for n, d in raw.items():
        _report(f"max attitude difference, Basilisk at h = 1/{n} s", d, "rad")
    assert raw[2] > 1e-5  # the coils and the periodic torque matter
    assert abs(raw[2] / raw[4] - 2.0) < 0.05 and abs(raw[4] / raw[8] - 2.0) < 0.05

    extrapolated = (8.0 * runs[8][0] - 6.0 * runs[4][0] + runs[2][0]) / 3.0
    d_att = np.abs(attitude - extrapolated).max()
    _report("max attitude difference, Basilisk extrapolated to h = 0", d_att, "rad")
    assert d_att < ATTITUDE_TOLERANCE
    # What remains is the project's own RK4 error at 1 s: at 1/8 s, with the
    # same torques, the project meets the extrapolation far closer.
    fine = _replay_project(fields, applied, substeps=8)
    d_fine = np.abs(fine - extrapolated).max()
    _report("max attitude difference, project at 1/8 s, Basilisk extrapolated", d_fine, "rad")
    assert d_fine < 0.1 * ATTITUDE_TOLERANCE
