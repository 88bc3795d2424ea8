"""ScaraTracking-v0: the RRFbR SCARA-like arm tracking the paper's six-phase set-point motion."""

from __future__ import annotations

from operator import truediv

import numpy as np

from fo_envs.controllers.cartesian import ERROR_DERIVATIVES, CartesianImpedanceController
from fo_envs.core.contract import PER_ACTUATOR, ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.envs.scara.gains import (
    SCARA_CONTROLLERS,
    SCARA_HD_THETA_PRINTED,
    SCARA_K_XYZ_DEFAULT,
    SCARA_K_XYZ_PRINTED,
    scara_gains,
)
from fo_envs.envs.scara.model import THETA_REF, ScaraArm

# Observation scales: each entry is divided by its scale so that it is of order one.
_E_SCALE = 5e-3  # m (peak tracking errors are a few mm)
_E_TH_SCALE = 1e-2  # rad
_DE_SCALE = 0.1  # m/s
_HE_SCALE = 2e-2  # m s^-1/2
_THDOT_SCALE = 2.0  # rad/s
_V_REF = 0.625  # m/s, the set point's peak velocity with the default motion
_A_REF = 10.4167  # m/s^2, its acceleration

# task="benchmark": the ranges of the conditions drawn per episode (uniform; reasons in docs/scara.md,
# "Benchmark task"). The paper's case (d = 0.15 m, t_mov = 0.3 s, alpha = 0.2, no payload) is the
# fastest, longest, most abrupt motion of the ranges: the paper's tuning holds over all of them.
#: m, on each axis: the centre of the episode's motion around x_ref (a work spot in the central zone)
BENCHMARK_CENTRE_OFFSET = 0.05
#: m: the length of each phase's move, in a direction drawn uniformly on the sphere
BENCHMARK_DISPLACEMENT = (0.05, 0.15)
BENCHMARK_T_MOV = (0.3, 0.6)  # s
BENCHMARK_T_STOP = (0.5, 1.0)  # s
BENCHMARK_ACCEL_FRACTION = (0.2, 0.4)  # alpha, the acceleration and deceleration share of t_mov
#: kg at the end-effector, unknown to the gravity compensation (up to link 6's own 3 kg)
BENCHMARK_PAYLOAD = (0.0, 3.0)
#: the safe workspace every set point stays in: the elbow theta_2 away from the stretched and folded
#: singularities, the parallelogram theta_3 within the balancing spring's design range (deg)
BENCHMARK_THETA2_DEG = (30.0, 150.0)
BENCHMARK_THETA3_DEG = 35.0
#: the motion keywords the benchmark draws itself (with task="benchmark" they must keep their defaults)
BENCHMARK_DRAWS = ("displacement", "t_mov", "t_stop", "accel_fraction")
#: points along each move of the paper motion that must be within the arm's reach (the ends included)
_REACH_SAMPLES = np.linspace(0.0, 1.0, 11)


#: The gains exactly as printed in the paper: ``gym.make(ID, **SCARA_PRINTED_GAINS)``.
#: With them the 5 ms loop is unstable for KHD (and for every controller with
#: ``error_derivative="backward"``); see docs/scara.md.
SCARA_PRINTED_GAINS = {"k_xyz": SCARA_K_XYZ_PRINTED, "hd_theta": SCARA_HD_THETA_PRINTED}


def scara_displacements(d: float) -> list[np.ndarray]:
    """The six phases' displacements [dx, dy, dz, dtheta].

    The paper lists five: (d,0,0), (0,0,d), (-d,0,0), (0,-d,0), (0,0,-d); we take the
    missing one as (0,d,0) in second place (+x, +y, +z, -x, -y, -z).
    """
    dirs = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (-1, 0, 0), (0, -1, 0), (0, 0, -1)]
    return [d * np.array([*v, 0.0]) for v in dirs]


def _per_axis(fmt: str, unit: str, scale: str, meaning: str, rot_unit: str, rot_scale: str):
    """The four ObsFields of a Cartesian quantity (x, y, z in ``unit``, theta in ``rot_unit``)."""
    return tuple(ObsField(fmt.format(c), rot_unit if c == "theta" else unit,
                          rot_scale if c == "theta" else scale, meaning.format(c))
                 for c in ("x", "y", "z", "theta"))


class ScaraTrackingEnv(ControlledEnv):
    """RRFbR SCARA-like arm under KD / KDHD / KHD Cartesian control (Bruzzone & Nodehi 2022).

    ## Description

    The default episode is the paper's case: the six-phase set-point motion of
    Section 4 (d = 0.15 m, t_mov = 0.3 s, t_stop = 1 s, alpha = 0.2; 15.6 s),
    Ts = 5 ms, n = 10, the gains of Section 5: tau = J^T (K' e + D e^(1) + HD e^(1/2)) + tau_g
    (eqs. 11, 17). The action is a residual joint torque added to the classical command
    (``action_mode="residual"``), or the whole torque (``"direct"``).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``:

    | i | actuator | residual mode: torque added | direct mode: torque |
    |---|---|---|---|
    | 0-3 | joint i+1 | ``residual_scale[i] * a_i`` (N m) | ``command_scale[i] * a_i`` (N m) |

    The sum is saturated at ``torque_limit`` if given (the paper bounds no torque).

    ## Observation Space

    ``Box(-inf, inf, (31,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    The errors and joint angles are the controller's measurement (``measured_error``,
    ``measured_error_rate``, ``measured_angles``: with ``sensor_noise_std`` on the angles; the
    velocities are the true ones). ``de_*`` is xdot_d - J thetadot whichever ``error_derivative``
    the controller uses. The metrics and the reward use MuJoCo's true end-effector site.

    ## Rewards

    ``tracking = -|e_xyz / 1 mm|^2 * Ts`` (so the episode's sum is -ISE / 1 mm^2) and
    ``effort = -effort_weight * sum_i (tau_i / effort_scale_i)^2 * Ts`` (the
    episode's sum is the ICE in normalized units); ``safety = -100`` on the step the
    error exceeds ``max_tracking_error`` (the episode then terminates).
    ``info["reward_terms"]`` holds the terms; they sum to the reward.

    ## Starting State

    Paper task: at rest at theta_ref, the set point at x_ref. Benchmark task (uniform draws): the
    motion's centre within +-5 cm of x_ref on each axis; six go-return moves of 5-15 cm, each in a
    direction uniform on the sphere, every set point inside the safe workspace (theta_2 in
    [30, 150] deg, |theta_3| <= 35 deg); t_mov 0.3-0.6 s, t_stop 0.5-1 s, alpha 0.2-0.4 (one per
    episode); a payload of 0-3 kg the gravity compensation does not know. The arm starts at rest
    at the centre; ``reset`` info ``"conditions"`` holds the draw, the observation does not.
    ``payload`` is the episode's payload (kg, in ``info["payload"]``). ``reset`` takes no options.

    ## Episode End

    Truncation after the 12 moves and stops, 12 (t_mov + t_stop): 15.6 s (3120 steps) in the paper
    task, 9.6-19.2 s in the benchmark. Termination when the error exceeds ``max_tracking_error`` or
    the simulation diverges.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``tracking_limit``: the true end-effector error exceeds ``max_tracking_error`` on an axis (the
    step that terminates); ``saturation``: a joint torque at ``torque_limit`` (never without one:
    the paper does not bound the torques).

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction). Also refused: "kd" with a non-zero ``hd_xyz`` or
    ``hd_theta``; ``payload_mass_range`` with lo > hi; a ``displacement`` that takes the paper
    motion out of the arm's reach (0.15 m is within it, 0.2 m is not); a motion shorter than one
    control period; with ``task="benchmark"``, a motion keyword off its default or a
    ``payload_mass_range`` (the benchmark draws them; ``payload_mass`` adds to the drawn payload).

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version.
    * v0: task, action_delay, sensor_noise_std and info['cost'] added; the default (paper) episode
      is unchanged.
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (types, NaN, inf, bounds, lengths; ``max_tracking_error`` must be finite,
      ``filter_order`` a whole number, ``displacement`` > 0 and within reach, ``accel_fraction`` in
      [0, 0.5] at construction, not at the first reset); ``reset`` refuses options. Every episode is
      bit-identical (tests/envs/test_scara_contract.py).
    """

    controllers = SCARA_CONTROLLERS
    batched = "fo_envs.envs.scara.batched:ScaraTrackingBatch"
    default_controller = "kdhd"
    command_names = ("tau_1", "tau_2", "tau_3", "tau_4")
    obs_fields = (
        *_per_axis("e_{}", "m", "5 mm", "x_d - x(theta), {} (measured)", "rad", "0.01 rad"),
        *_per_axis("de_{}", "m/s", "0.1 m/s", "xdot_d - J(theta) thetadot, {}", "rad/s", "0.1 rad/s"),
        *_per_axis("hde_{}", "m s^-1/2", "0.02 m s^-1/2", "e^(1/2), {}: the controller's GL filter "
                   "(eqs. 15-16, n = filter_order)", "rad s^-1/2", "0.02 rad s^-1/2"),
        *(ObsField(f"theta_{i}", "rad", "1", f"joint {i} angle minus theta_ref (measured)")
          for i in range(1, 5)),
        *(ObsField(f"dtheta_{i}", "rad/s", "2 rad/s", f"joint {i} velocity") for i in range(1, 5)),
        *(ObsField(f"tau_c_{i}", "N m", f"command_scale[{i - 1}]",
                   f"the classical controller's torque on joint {i} at this sample") for i in range(1, 5)),
        *(ObsField(f"v_ref_{c}", "m/s", "0.625 m/s", f"set-point velocity, {c}") for c in "xyz"),
        *(ObsField(f"a_ref_{c}", "m/s^2", "10.4167 m/s^2", f"set-point acceleration, {c}") for c in "xyz"),
        ObsField("phase", "1", "1", "t / episode duration"),
    )
    scenario_params = (
        Param("d_xyz", float, None, "translational damping D (eq. 11); None: 5000 (KD), 2500 (KDHD), "
              "0 (KHD)", unit="N s/m", ge=0, optional=True),
        Param("hd_xyz", float, None, "translational half-derivative gain HD (eq. 14); None: 0 (KD), "
              "23600 (KDHD), 47200 (KHD)", unit="N s^1/2/m", ge=0, optional=True),
        Param("hd_theta", float, None, "rotational half-derivative gain; None: 0 (KD), 24 (KDHD, KHD; "
              "printed 2.4e4)", unit="N m s^1/2/rad", ge=0, optional=True),
        Param("k_xyz", float, SCARA_K_XYZ_DEFAULT, "translational stiffness K (printed 8e5)", unit="N/m",
              gt=0),
        Param("error_derivative", str, "backward", "e^(1) of the controller: `backward`, the difference "
              "(e_k - e_k-1) / Ts; `velocity`, xdot_d - J thetadot", choices=ERROR_DERIVATIVES),
        SHARED["control_dt"].replace(default=0.005, meaning="Ts, the controller's sampling period, one "
                                     "env step"),
        SHARED["physics_dt"].replace(default=0.001),
        Param("filter_order", int, 10, "n, the GL filter's memory (eqs. 15-16)", ge=0),
        Param("displacement", float, 0.15, "d, the length of each phase's move (paper task)", unit="m", gt=0),
        Param("t_mov", float, 0.3, "duration of each move (paper task)", unit="s", gt=0),
        Param("t_stop", float, 1.0, "stop after each move (paper task)", unit="s", gt=0),
        Param("accel_fraction", float, 0.2, "alpha: the acceleration and deceleration share of t_mov "
              "(paper task)", ge=0, le=0.5),
        SHARED["residual_scale"].replace(default=(20.0, 20.0, 20.0, 0.5), unit="N m",
                                         meaning="joint torque per unit of residual action"),
        SHARED["command_scale"].replace(default=(400.0, 400.0, 400.0, 10.0), unit="N m",
                                        meaning="joint torque per unit of direct action"),
        Param("effort_scale", float, (100.0, 100.0, 100.0, 1.0), "torque that counts 1 in the effort term",
              unit="N m", gt=0, shape=PER_ACTUATOR),
        SHARED["effort_weight"].replace(default=1.0),
        Param("torque_limit", float, None, "saturation of the applied joint torques; None: none (as in "
              "the paper)", unit="N m", gt=0, shape=PER_ACTUATOR, optional=True),
        Param("max_tracking_error", float, 0.05, "a true end-effector error beyond it on an axis ends the "
              "episode (safety term)", unit="m", gt=0),
        Param("payload_mass", float, 0.0, "mass at the end-effector, unknown to the gravity compensation "
              "(added to the benchmark's draw)", unit="kg", ge=0),
        Param("payload_mass_range", float, None, "(lo, hi), lo <= hi: a payload drawn uniformly at each "
              "reset and added to payload_mass (paper task); None: none", unit="kg", ge=0, shape=2,
              optional=True),
        SHARED["sensor_noise_std"].replace(unit="rad", meaning="Gaussian noise on the joint angles the "
                                           "controller measures (from the env's np_random)"),
        Param("metrics_every_substep", bool, False, "one metrics sample per physics step, not per "
              "control step (slower)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        if kw.controller == "kd" and any(v not in (None, 0.0) for v in (kw.hd_xyz, kw.hd_theta)):
            raise ValueError("controller 'kd' has no half-derivative term, got "
                             f"hd_xyz={kw.hd_xyz!r}, hd_theta={kw.hd_theta!r}; use 'kdhd' to set them")
        if kw.payload_mass_range is not None and kw.payload_mass_range[0] > kw.payload_mass_range[1]:
            raise ValueError(f"payload_mass_range must be (lo, hi) with 0 <= lo <= hi kg, "
                             f"got {kw.payload_mass_range!r}")
        if kw.task == "benchmark":
            defaults = {p.name: p.default for p in self.params}
            fixed = [k for k in BENCHMARK_DRAWS if kw[k] != defaults[k]]
            fixed += ["payload_mass_range"] if kw.payload_mass_range is not None else []
            if fixed:
                raise ValueError(
                    f"task='benchmark' draws the motion and the payload itself; leave {', '.join(fixed)} "
                    "at the default (or use task='paper' to set them)")
        if round(12 * (kw.t_mov + kw.t_stop) / kw.control_dt) < 1:
            raise ValueError(f"the motion, 12 (t_mov + t_stop) = {12 * (kw.t_mov + kw.t_stop)} s, must last "
                             f"at least one control period (control_dt = {kw.control_dt} s)")

    def _scenario_build(self, kw) -> ScenarioSetup:
        self.arm = ScaraArm()
        self.x_ref = self.arm.forward_kinematics(THETA_REF)
        moves = scara_displacements(kw.displacement)
        for dx in moves:  # a set point out of reach is a motion the arm cannot follow (needs the arm)
            for s in _REACH_SAMPLES:
                try:
                    self.arm.inverse_kinematics(self.x_ref + s * dx)
                except ValueError as err:
                    raise ValueError(f"displacement {kw.displacement!r} m takes the paper motion out of the "
                                     f"arm's reach ({err}); 0.15 m (the paper's) is within it") from None
        self.controller = CartesianImpedanceController(
            scara_gains(kw.controller, kw.d_xyz, kw.hd_xyz, kw.hd_theta, k_xyz=kw.k_xyz),
            dt=kw.control_dt, n=kw.filter_order, error_derivative=kw.error_derivative,
        )
        self.paper_setpoint = GoReturnSetpoint(
            x0=self.x_ref, displacements=moves, t_mov=kw.t_mov, t_stop=kw.t_stop, alpha=kw.accel_fraction,
        )
        self.setpoint = self.paper_setpoint  # the episode's; the benchmark task draws one per reset
        self.effort_scale = self._per_actuator(kw.effort_scale, 4)
        self.max_tracking_error = kw.max_tracking_error
        self.payload_mass, self.payload_mass_range = kw.payload_mass, kw.payload_mass_range
        self.payload = self.payload_mass
        #: the controller's measurement at the latest sample (what it and the observation see): the
        #: joint angles (rad, with the sensor noise), e = x_d - x(theta) and xdot_d - J(theta) thetadot
        self.measured_angles = THETA_REF.copy()
        self.measured_error = np.zeros(4)
        self.measured_error_rate = np.zeros(4)
        self.measured_velocities = np.zeros(4)  # the joint velocities at that sample (rad/s, true)
        self._ref_cache = (None, None, None)  # (set point, t, its value): see _reference
        self._error_cache = (None, None, None, None)  # (set point, key, its value): see _true_error
        self._effort_scale_list = self.effort_scale.tolist()
        command_scale = np.broadcast_to(np.asarray(kw.command_scale, dtype=float), (4,))
        return ScenarioSetup(
            model=self.arm.model, data=self.arm.data,
            n_steps=int(round(self.setpoint.duration / kw.control_dt)),
            residual_scale=kw.residual_scale, command_scale=kw.command_scale,
            command_limit=kw.torque_limit, metrics_every_substep=kw.metrics_every_substep,
            obs_scales={"5 mm": _E_SCALE, "0.01 rad": _E_TH_SCALE, "0.1 m/s": _DE_SCALE,
                        "0.1 rad/s": _DE_SCALE, "0.02 m s^-1/2": _HE_SCALE, "0.02 rad s^-1/2": _HE_SCALE,
                        "1": 1.0, "2 rad/s": _THDOT_SCALE, "0.625 m/s": _V_REF, "10.4167 m/s^2": _A_REF,
                        **{f"command_scale[{i}]": float(v) for i, v in enumerate(command_scale)}},
        )

    # ---- episode hooks ------------------------------------------------------------------
    def in_safe_workspace(self, x) -> bool:
        """Whether the point E at ``x`` ([x, y, z], m) is inside the benchmark's safe workspace
        (reachable, theta_2 and theta_3 within ``BENCHMARK_THETA2_DEG``, ``BENCHMARK_THETA3_DEG``)."""
        try:
            theta = self.arm.inverse_kinematics([*x, 0.0])
        except ValueError:
            return False
        t2, t3 = np.rad2deg(theta[1]), np.rad2deg(theta[2])
        lo, hi = BENCHMARK_THETA2_DEG
        return bool(lo <= t2 <= hi and abs(t3) <= BENCHMARK_THETA3_DEG)

    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        """The benchmark's episode (the class docstring's Starting State; docs/scara.md)."""
        centre = self.x_ref[:3] + rng.uniform(-BENCHMARK_CENTRE_OFFSET, BENCHMARK_CENTRE_OFFSET, 3)
        out = {f"centre_{c}": float(v) for c, v in zip("xyz", centre, strict=True)}
        along = np.linspace(0.0, 1.0, 11)
        for i in range(1, 7):
            for _ in range(1000):  # redraw a move that would leave the safe workspace (1 % do)
                u = rng.normal(size=3)
                dx = rng.uniform(*BENCHMARK_DISPLACEMENT) * u / np.linalg.norm(u)
                if all(self.in_safe_workspace(centre + s * dx) for s in along):
                    break
            else:  # cannot happen with these ranges: the centre is always well inside
                raise RuntimeError(f"no move from the centre {centre.tolist()} m stays in the workspace")
            out.update({f"d{c}_{i}": float(v) for c, v in zip("xyz", dx, strict=True)})
        out["t_mov"] = float(rng.uniform(*BENCHMARK_T_MOV))
        out["t_stop"] = float(rng.uniform(*BENCHMARK_T_STOP))
        out["accel_fraction"] = float(rng.uniform(*BENCHMARK_ACCEL_FRACTION))
        out["payload"] = float(rng.uniform(*BENCHMARK_PAYLOAD))
        return out

    def _scenario_reset(self, options) -> None:
        c = self.task_conditions
        payload = self.payload_mass
        if c:  # benchmark: this episode's motion, start and payload
            centre = np.array([c["centre_x"], c["centre_y"], c["centre_z"], 0.0])
            moves = [np.array([c[f"dx_{i}"], c[f"dy_{i}"], c[f"dz_{i}"], 0.0]) for i in range(1, 7)]
            self.setpoint = GoReturnSetpoint(x0=centre, displacements=moves, t_mov=c["t_mov"],
                                             t_stop=c["t_stop"], alpha=c["accel_fraction"])
            theta0 = self.arm.inverse_kinematics(centre)
            payload += c["payload"]
        else:
            self.setpoint = self.paper_setpoint
            theta0 = THETA_REF
            if self.payload_mass_range is not None:
                payload += float(self.np_random.uniform(*self.payload_mass_range))
        self.n_steps = int(round(self.setpoint.duration / self.control_dt))
        self.arm.set_payload(payload)
        self.payload = payload
        self.arm.set_joint_state(theta0)
        self.controller.reset()
        self.metrics = EpisodeMetrics(self.metrics_dt, ("x", "y", "z"), self.command_names)

    def _sensed_joint_angles(self) -> np.ndarray:
        """The joint angles the controller sees (rad): the true ones plus the sensor noise."""
        theta = self.arm.joint_angles()
        if self.sensor_noise_std > 0:
            theta = theta + self.np_random.normal(0.0, self.sensor_noise_std, 4)
        return theta

    def _scenario_classical_command(self) -> np.ndarray:
        theta = self._sensed_joint_angles()
        x_d, v_d, _ = self._reference(self.time)
        x, jac, tau_g = self.arm.controller_model(theta)  # one evaluation of the sines and cosines
        theta_dot = self.arm.joint_velocities()
        self.measured_angles, self.measured_velocities = theta, theta_dot
        self.measured_error = x_d - x
        self.measured_error_rate = v_d - jac @ theta_dot
        return self.controller.command(self.measured_error, self.measured_error_rate, jac, tau_g)

    #: the keys of _scenario_obs_values, in the order it lists the values
    _OBS_KEYS = (*(f"{q}_{c}" for q in ("e", "de", "hde") for c in ("x", "y", "z", "theta")),
                 *(f"{q}_{i}" for q in ("theta", "dtheta", "tau_c") for i in range(1, 5)),
                 *(f"{q}_{c}" for q in ("v_ref", "a_ref") for c in "xyz"), "phase")

    def _scenario_obs_values(self) -> dict[str, float]:
        # the values as Python floats, listed in _OBS_KEYS' order (for speed: no per-entry numpy scalars
        # or f-strings; the same numbers); the velocities are the ones measured at this sample
        _, v_d, a_d = self._reference(self.time)
        values = (*self.measured_error.tolist(), *self.measured_error_rate.tolist(),
                  *self.controller.last_half_derivative.tolist(),
                  *(self.measured_angles - THETA_REF).tolist(), *self.measured_velocities.tolist(),
                  *self.classical_command.tolist(), *v_d[:3].tolist(), *a_d[:3].tolist(),
                  self.time / self.setpoint.duration)
        return dict(zip(self._OBS_KEYS, values, strict=True))

    def _reference(self, t: float):
        """Set point (x, xdot, xddot) at ``t``, evaluated once per instant and set point (a cache of
        a pure function: the hot path asks several times)."""
        setpoint, t_cached, ref = self._ref_cache
        if setpoint is not self.setpoint or t_cached != t:
            ref = self.setpoint(t)
            self._ref_cache = (self.setpoint, t, ref)
        return ref

    def tracking_error(self, t: float) -> np.ndarray:
        """True translational error x_d(t) - x of point E (m), from MuJoCo's site."""
        return self._reference(t)[0][:3] - self.arm.end_effector_position()

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, self.tracking_error(t), command)

    def _true_error(self) -> tuple[np.ndarray, bool]:
        """(``tracking_error(self.time)``, whether it exceeds ``max_tracking_error`` on an axis): a cache
        keyed on all they depend on (the set point, the time, MuJoCo's end-effector position and the
        limit), as the reward, the termination and the cost each ask at the same instant."""
        setpoint, key, e, over = self._error_cache
        key_now = (self.time, self.arm.end_effector_position().tolist(), self.max_tracking_error)
        if setpoint is not self.setpoint or key != key_now:
            e = self.tracking_error(self.time)
            over = bool(np.abs(e).max() > self.max_tracking_error)
            self._error_cache = (self.setpoint, key_now, e, over)
        return e, over

    def _over_error_limit(self) -> bool:
        """Whether the true error now exceeds ``max_tracking_error`` on an axis (safety, end, cost)."""
        return self._true_error()[1]

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        e, over = self._true_error()
        # sum_i (tau_i / effort_scale_i)^2 in Python floats, for speed: numpy's division and square
        # entry by entry, summed left to right as numpy sums 4 entries (the same bits, tested)
        effort = sum([x * x for x in map(truediv, command.tolist(), self._effort_scale_list)])
        terms = {
            "tracking": -float(e @ e) / 1e-6 * self.control_dt,
            "effort": -self.effort_weight * effort * self.control_dt,
        }
        if over:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return self._over_error_limit()

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``tracking_limit``: the error over ``max_tracking_error``; ``saturation``: a torque at
        ``torque_limit`` (the paper bounds neither; both limits are this env's keywords)."""
        return {"tracking_limit": float(self._over_error_limit()),
                "saturation": float(self._saturated(command))}

    def _scenario_info(self) -> dict:
        return {"payload": self.payload}

    def _scenario_metrics(self) -> dict:
        out = self.metrics.summary(
            settle_windows=self.setpoint.rest_windows(), settle_band=1e-4
        )
        out["settling_band"] = 1e-4
        return out

    def _render_camera(self):
        return "overview"
