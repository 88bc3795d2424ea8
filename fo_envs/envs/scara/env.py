"""ScaraTracking-v0: the RRFbR SCARA-like arm tracking the paper's six-phase set-point motion."""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.cartesian import (
    ERROR_DERIVATIVES,
    SCARA_CONTROLLERS,
    SCARA_HD_THETA_PRINTED,
    SCARA_K_XYZ_DEFAULT,
    SCARA_K_XYZ_PRINTED,
    CartesianImpedanceController,
    scara_gains,
)
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.core.validation import check_choice, check_positive, check_time_steps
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
_MOTION_DEFAULTS = {"displacement": 0.15, "t_mov": 0.3, "t_stop": 1.0, "accel_fraction": 0.2}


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


class ScaraTrackingEnv(ControlledEnv, EzPickle):
    """RRFbR SCARA-like arm under KD / KDHD / KHD Cartesian control (Bruzzone & Nodehi 2022).

    The default episode is the paper's case: the six-phase set-point motion of
    Section 4 (d = 0.15 m, t_mov = 0.3 s, t_stop = 1 s, alpha = 0.2; 15.6 s),
    Ts = 5 ms, n = 10, the gains of Section 5. The action is a residual joint
    torque added to the classical command (``action_mode="residual"``), or the
    whole torque (``"direct"``).

    ## Arguments (the benchmark's; the others in docs/scara.md)

    * ``task``: ``"paper"`` (default), the paper's one episode; ``"benchmark"``, an episode drawn at
      ``reset(seed=...)`` (Starting State). With it, ``displacement``, ``t_mov``, ``t_stop``,
      ``accel_fraction`` must keep their defaults and ``payload_mass_range`` must be None (the
      benchmark draws them); ``payload_mass`` adds to the drawn payload.
    * ``action_delay``: control periods (5 ms each) between a command and its application (0).
    * ``sensor_noise_std``: std (rad) of Gaussian noise on the measured joint angles the controller
      (and the observation) sees; 0 by default.

    ## Starting State

    Paper task: at rest at theta_ref, the set point at x_ref. Benchmark task (uniform draws): the
    motion's centre within +-5 cm of x_ref on each axis; six go-return moves of 5-15 cm, each in a
    direction uniform on the sphere, every set point inside the safe workspace (theta_2 in
    [30, 150] deg, |theta_3| <= 35 deg); t_mov 0.3-0.6 s, t_stop 0.5-1 s, alpha 0.2-0.4 (one per
    episode); a payload of 0-3 kg the gravity compensation does not know. The arm starts at rest
    at the centre; ``reset`` info ``"conditions"`` holds the draw, the observation does not.

    ## Episode End

    Truncation after the 12 moves and stops, 12 (t_mov + t_stop): 15.6 s (3120 steps) in the paper
    task, 9.6-19.2 s in the benchmark. Termination when the error exceeds ``max_tracking_error`` or
    the simulation diverges.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``tracking_limit``: the true end-effector error exceeds ``max_tracking_error`` on an axis (the
    step that terminates); ``saturation``: a joint torque at ``torque_limit`` (never without one:
    the paper does not bound the torques).

    ## Action space (Box(-1, 1, (4,)))

    | i | actuator | residual mode: torque added | direct mode: torque |
    |---|---|---|---|
    | 0-3 | joint i+1 | ``residual_scale[i] * a_i`` (N m) | ``command_scale[i] * a_i`` (N m) |

    ## Observation space (Box(-inf, inf, (31,)), float32)

    | i | name | meaning | unit / scale |
    |---|---|---|---|
    | 0-3 | e_x, e_y, e_z, e_theta | x_d - x(theta) | / 5 mm, 5 mm, 5 mm, 0.01 rad |
    | 4-7 | de_* | first derivative of the error, xdot_d - J thetadot | / 0.1 m/s (0.1 rad/s) |
    | 8-11 | hde_* | half derivative of the error (GL, n = 10) | / 0.02 m s^-1/2 |
    | 12-15 | theta_1..4 | joint angles minus theta_ref | rad |
    | 16-19 | dtheta_1..4 | joint velocities | / 2 rad/s |
    | 20-23 | tau_c_1..4 | the classical controller's torque | / command_scale |
    | 24-26 | v_ref_x,y,z | set-point velocity | / 0.625 m/s |
    | 27-29 | a_ref_x,y,z | set-point acceleration | / 10.4167 m/s^2 |
    | 30 | phase | t / episode duration | 1 |

    ## Reward

    ``tracking = -|e_xyz / 1 mm|^2 * Ts`` (so the episode's sum is -ISE / 1 mm^2) and
    ``effort = -effort_weight * sum_i (tau_i / effort_scale_i)^2 * Ts`` (the
    episode's sum is the ICE in normalized units); ``safety = -100`` on the step the
    error exceeds ``max_tracking_error`` (the episode then terminates).
    ``info["reward_terms"]`` holds the terms; they sum to the reward.

    ## Version History

    * v0: initial version.
    * v0: task, action_delay, sensor_noise_std and info['cost'] added; the default (paper) episode
      is unchanged.
    """

    def __init__(
        self,
        controller: str = "kdhd",
        action_mode: str = "residual",
        d_xyz: float | None = None,
        hd_xyz: float | None = None,
        hd_theta: float | None = None,
        k_xyz: float = SCARA_K_XYZ_DEFAULT,
        error_derivative: str = "backward",
        control_dt: float = 0.005,
        physics_dt: float = 0.001,
        filter_order: int = 10,
        displacement: float = 0.15,
        t_mov: float = 0.3,
        t_stop: float = 1.0,
        accel_fraction: float = 0.2,
        residual_scale=(20.0, 20.0, 20.0, 0.5),
        command_scale=(400.0, 400.0, 400.0, 10.0),
        effort_scale=(100.0, 100.0, 100.0, 1.0),
        effort_weight: float = 1.0,
        torque_limit=None,
        max_tracking_error: float = 0.05,
        payload_mass: float = 0.0,
        payload_mass_range: tuple[float, float] | None = None,
        sensor_noise_std: float = 0.0,
        metrics_every_substep: bool = False,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, controller, action_mode, d_xyz, hd_xyz, hd_theta, k_xyz, error_derivative,
            control_dt, physics_dt, filter_order, displacement, t_mov, t_stop,
            accel_fraction, residual_scale, command_scale, effort_scale, effort_weight,
            torque_limit, max_tracking_error, payload_mass, payload_mass_range,
            sensor_noise_std, metrics_every_substep, render_mode, task, action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_positive("t_mov", t_mov, "s")
        check_positive("t_stop", t_stop, "s")
        check_choice("controller", controller, SCARA_CONTROLLERS)
        check_choice("error_derivative", error_derivative, ERROR_DERIVATIVES)
        for name, v in (("effort_weight", effort_weight), ("payload_mass", payload_mass),
                        ("sensor_noise_std", sensor_noise_std)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not max_tracking_error > 0:
            raise ValueError(f"max_tracking_error must be > 0 m, got {max_tracking_error!r}")
        if payload_mass_range is not None:
            lo, hi = payload_mass_range
            if not (0 <= lo <= hi and np.isfinite(hi)):
                raise ValueError(
                    f"payload_mass_range must be (lo, hi) with 0 <= lo <= hi kg, got {payload_mass_range!r}"
                )
        if task == "benchmark":
            given = {"displacement": displacement, "t_mov": t_mov, "t_stop": t_stop,
                     "accel_fraction": accel_fraction}
            fixed = [k for k, v in given.items() if v != _MOTION_DEFAULTS[k]]
            fixed += ["payload_mass_range"] if payload_mass_range is not None else []
            if fixed:
                raise ValueError(
                    f"task='benchmark' draws the motion and the payload itself; leave {', '.join(fixed)} "
                    "at the default (or use task='paper' to set them)")
        self.controller_name = controller
        self.arm = ScaraArm()
        self.mj_model, self.mj_data = self.arm.model, self.arm.data
        self.controller = CartesianImpedanceController(
            scara_gains(controller, d_xyz, hd_xyz, hd_theta, k_xyz=k_xyz),
            dt=control_dt, n=filter_order, error_derivative=error_derivative,
        )
        self.x_ref = self.arm.forward_kinematics(THETA_REF)
        self.paper_setpoint = GoReturnSetpoint(
            x0=self.x_ref, displacements=scara_displacements(displacement),
            t_mov=t_mov, t_stop=t_stop, alpha=accel_fraction,
        )
        self.setpoint = self.paper_setpoint  # the episode's; the benchmark task draws one per reset
        self.effort_scale = self._per_actuator("effort_scale", effort_scale, 4)
        self.effort_weight = float(effort_weight)
        self.max_tracking_error = float(max_tracking_error)
        self.payload_mass = float(payload_mass)
        self.payload_mass_range = payload_mass_range
        self.sensor_noise_std = float(sensor_noise_std)
        names = ("x", "y", "z", "theta")
        obs_names = (
            *(f"e_{c}" for c in names), *(f"de_{c}" for c in names),
            *(f"hde_{c}" for c in names), *(f"theta_{i}" for i in range(1, 5)),
            *(f"dtheta_{i}" for i in range(1, 5)), *(f"tau_c_{i}" for i in range(1, 5)),
            "v_ref_x", "v_ref_y", "v_ref_z", "a_ref_x", "a_ref_y", "a_ref_z", "phase",
        )
        n_steps = int(round(self.setpoint.duration / control_dt))
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt, n_steps=n_steps,
            action_mode=action_mode, command_names=("tau_1", "tau_2", "tau_3", "tau_4"),
            residual_scale=residual_scale, command_scale=command_scale,
            command_limit=torque_limit, obs_names=obs_names, render_mode=render_mode,
            metrics_every_substep=metrics_every_substep, task=task, action_delay=action_delay,
        )
        self._obs_scale = np.concatenate([
            [_E_SCALE] * 3 + [_E_TH_SCALE], [_DE_SCALE] * 4, [_HE_SCALE] * 4, [1.0] * 4,
            [_THDOT_SCALE] * 4, self.command_scale, [_V_REF] * 3, [_A_REF] * 3, [1.0],
        ])
        self.metrics = EpisodeMetrics(self.metrics_dt, ("x", "y", "z"), self.command_names)
        self._e = np.zeros(4)
        self._de = np.zeros(4)
        self._hde = np.zeros(4)
        self._ref = (self.x_ref, np.zeros(4), np.zeros(4))
        self._ref_time = 0.0

    # ---- scenario hooks -----------------------------------------------------------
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

    def _scenario_reset(self, options: dict) -> None:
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
        self._ref_time = -1.0
        self.controller.reset()
        self.metrics = EpisodeMetrics(self.metrics_dt, ("x", "y", "z"), self.command_names)

    def _scenario_classical_command(self) -> np.ndarray:
        theta = self.arm.joint_angles()
        theta_dot = self.arm.joint_velocities()
        if self.sensor_noise_std > 0:
            theta = theta + self.np_random.normal(0.0, self.sensor_noise_std, 4)
        x_d, v_d, _ = self._reference(self.time)
        jac = self.arm.jacobian(theta)
        self._e = x_d - self.arm.forward_kinematics(theta)
        self._de = v_d - jac @ theta_dot
        self._theta, self._theta_dot = theta, theta_dot
        tau = self.controller.command(self._e, self._de, jac, self.arm.gravity_compensation(theta))
        self._hde = self.controller.last_half_derivative
        return tau

    def _scenario_observation(self) -> np.ndarray:
        _, v_d, a_d = self._ref
        raw = np.concatenate([
            self._e, self._de, self._hde, self._theta - THETA_REF, self._theta_dot,
            self.classical_command, v_d[:3], a_d[:3], [self.time / self.setpoint.duration],
        ])
        return (raw / self._obs_scale).astype(np.float32)

    def _reference(self, t: float):
        """Set point at ``t``, evaluated once per instant (the hot path asks several times)."""
        if t != self._ref_time:
            self._ref = self.setpoint(t)
            self._ref_time = t
        return self._ref

    def tracking_error(self, t: float) -> np.ndarray:
        """True translational error x_d(t) - x of point E (m), from MuJoCo's site."""
        return self._reference(t)[0][:3] - self.arm.end_effector_position()

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, self.tracking_error(t), command)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        e = self._e_true = self.tracking_error(self.time)
        terms = {
            "tracking": -float(e @ e) / 1e-6 * self.control_dt,
            "effort": -self.effort_weight
            * float(np.sum((command / self.effort_scale) ** 2)) * self.control_dt,
        }
        if np.abs(e).max() > self.max_tracking_error:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return bool(np.abs(self._e_true).max() > self.max_tracking_error)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``tracking_limit``: the error over ``max_tracking_error``; ``saturation``: a torque at
        ``torque_limit`` (the paper bounds neither; both limits are this env's keywords)."""
        return {"tracking_limit": float(np.abs(self._e_true).max() > self.max_tracking_error),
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
