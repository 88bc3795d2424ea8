"""ScaraIsoPath-v0: the RRPR SCARA tracking the ISO 9283 cube path under PD / PDD^1/2."""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.pdd import PDD_CONTROLLERS
from fo_envs.controllers.rrpr import (
    ALPHA_MAX,
    GAIN_SETS,
    SAMPLING_T,
    SCHEMES,
    TABLE_III,
    WN,
    RrprPositionController,
    cartesian_gains,
    decoupled_tuning,
)
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.validation import check_choice, check_positive, check_time_steps
from fo_envs.envs.rrpr.model import Q3_RANGE, RrprScara
from fo_envs.envs.rrpr.path import PATH_ORDERS, IsoPath

#: default gain set per controller (Table III): the PD is set a, the PDD^1/2 the strongest, f
DEFAULT_GAIN_SET = {"pd": "a", "pdd": "f"}
SETTLING_BAND = 1e-3  # m, after the path ends
#: task="benchmark": the path speed (m/s), uniform between the paper's two speeds (Figures 8-9)
BENCHMARK_SPEED = (0.25, 0.5)
#: task="benchmark": the payload at point E (kg), uniform; not in the controller's model
BENCHMARK_PAYLOAD = (0.0, 2.0)
#: task="benchmark": the order of the vertices, each with probability 1/2 (path.PATH_ORDERS)
BENCHMARK_PATH_ORDERS = ("perimeter", "listed")
_E_SCALE = 0.01  # m (and rad): tracking errors are centimetres at these gains
_DE_SCALE = 0.1  # per s
_HE_SCALE = 0.1  # per s^1/2


class ScaraIsoPathEnv(ControlledEnv, EzPickle):
    """RRPR SCARA (Table II) along the ISO 9283 path under PD / PDD^1/2 (Bruzzone & Bozzini).

    The default episode is the paper's case: the rectangle A'B'C'D' of Table II (Section 4;
    ``path_order="perimeter"``, or the listed bow-tie A'C'B'D' with ``"listed"``) from A' at
    constant speed ``speed`` (0.25 or 0.5 m/s) and constant orientation theta = 0, then
    ``t_rest`` = 1 s at rest at A'; T = 0.01 s, wn = 10 rad/s, alpha_max = 10 pi rad/s^2,
    Table III's gain set (``a`` PD, ``f`` PDD^1/2 by default; ``xi`` overrides its xi, e.g.
    with ``tune_xi``'s), gravity compensated exactly.
    The arm starts at rest at A'.

    ## Action space (Box(-1, 1, (4,)))

    | i | actuator | residual mode (default) | direct mode |
    |---|---|---|---|
    | 0, 1, 3 | joints 1, 2, 4 (N m) | adds ``residual_scale[i] * a_i`` | ``command_scale[i] * a_i`` |
    | 2 | joint 3, the quill (N) | adds ``residual_scale[2] * a_2`` | ``command_scale[2] * a_2`` |

    Defaults: residual_scale = 0.1 tau_max, command_scale = the actuator limit
    tau_max + |G| (G only on joint 3); the applied command is clipped at that limit.

    ## Observation space (Box(-inf, inf, (32,)), float32)

    | i | name | meaning | unit, divided by |
    |---|---|---|---|
    | 0-3 | e_x, e_y, e_z, e_theta | x_d - x(q) (measured) | m, rad; / 0.01 |
    | 4-7 | ec_1..4 | the PDD's input: q_d - q (joint), J^-1 e (inverse), e (transpose) | / 0.01 |
    | 8-11 | dec_1..4 | its backward difference (eq. 3) | / 0.1 s^-1 |
    | 12-15 | hdec_1..4 | its half derivative (eq. 2) | / 0.1 s^-1/2 |
    | 16-19 | q_1..4 | joint positions minus those at A' | rad, m |
    | 20-23 | dq_1..4 | joint velocities | rad/s, m/s |
    | 24-27 | tau_c_1..4 | the classical command | / command_scale |
    | 28-30 | v_ref_x, y, z | path velocity | / speed |
    | 31 | phase | t / duration | 1 |

    ## Reward

    ``tracking = -(|e_xyz| / 1 cm)^2 T``; ``effort = -effort_weight sum_i ((tau_i - G_i) /
    tau_max_i)^2 T``; ``saturation = -saturation_weight (number of actuators at their PDD
    limit |tau_i - G_i| >= tau_max_i) T``; ``safety = -100`` when |e| exceeds
    ``max_tracking_error`` (the episode then terminates). They sum to the reward.

    ## Arguments (besides the paper's; all in docs/rrpr_scara.md)

    * ``task``: ``"paper"`` (default), the path of ``speed`` and ``path_order`` with Table II's
      arm, exactly as before; ``"benchmark"``, conditions drawn at ``reset(seed=...)``.
    * ``action_delay``: control periods (T) between a command and its application (0 by default).
    * ``sensor_noise_std``: Gaussian noise on the joint positions the controller measures (rad
      for joints 1, 2, 4, m for the quill), from ``self.np_random`` (0 by default).

    ## Starting State

    At rest at A'. ``task="benchmark"`` draws (``env.task_conditions``, the reset info's
    ``"conditions"``) the speed, uniform in BENCHMARK_SPEED = 0.25-0.5 m/s (the paper's two
    speeds), the payload at point E, uniform in BENCHMARK_PAYLOAD = 0-2 kg (in MuJoCo only: the
    controller's gravity compensation and tuning keep Table II's masses), and the path order,
    ``"perimeter"`` or ``"listed"``. The observation holds the reference (v_ref / the
    constructor's ``speed``), never the payload.

    ## Episode End

    Truncated when the path and ``t_rest`` are done (the benchmark's episodes last 633-1306
    steps); terminated when |x_d - x| > ``max_tracking_error`` or on divergence.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``tracking_limit``: |x_d - x| > ``max_tracking_error``; ``stroke_limit``: the quill at an
    end of its stroke Q3_RANGE = [0, 0.8] m (the end stop; the paper gives no stroke).

    ## Version History

    * v0: initial version.
    * v0: task, action_delay and info['cost'] added (sensor_noise_std was already an option);
      the default (paper) episode is unchanged.
    """

    def __init__(
        self,
        scheme: str = "inverse_jacobian",
        controller: str = "pdd",
        gain_set: str | None = None,
        speed: float = 0.25,
        xi: float | None = None,
        action_mode: str = "residual",
        path_order: str = "perimeter",
        kp: float | None = None,
        kd: float | None = None,
        khd: float | None = None,
        wn: float = WN,
        alpha_max: float = ALPHA_MAX,
        gravity: bool = True,
        gravity_compensation: bool = True,
        elbow: float = 1.0,
        t_rest: float = 1.0,
        control_dt: float = SAMPLING_T,
        physics_dt: float = 0.001,
        residual_scale=None,
        command_scale=None,
        effort_weight: float = 0.01,
        saturation_weight: float = 0.1,
        max_tracking_error: float = 0.2,
        sensor_noise_std: float = 0.0,
        metrics_every_substep: bool = False,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, scheme, controller, gain_set, speed, xi, action_mode, path_order, kp, kd, khd, wn,
            alpha_max, gravity, gravity_compensation, elbow, t_rest, control_dt, physics_dt,
            residual_scale, command_scale, effort_weight, saturation_weight, max_tracking_error,
            sensor_noise_std, metrics_every_substep, render_mode, task, action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_positive("t_rest", t_rest, "s")
        check_choice("scheme", scheme, SCHEMES)
        check_choice("controller", controller, PDD_CONTROLLERS)
        check_choice("path_order", path_order, tuple(PATH_ORDERS))
        if gain_set is None:
            gain_set = DEFAULT_GAIN_SET[controller]
        check_choice("gain_set", gain_set, GAIN_SETS)
        if controller == "pd" and gain_set != "a":
            raise ValueError(f"gain_set {gain_set!r} is a PDD^1/2 set (gamma = {TABLE_III[gain_set][1]}); "
                             "the PD is gain set 'a'; use controller='pdd' for sets 'b'-'f'")
        if controller == "pdd" and gain_set == "a":
            raise ValueError("gain set 'a' is the PD (gamma = 0); use controller='pd', or gain_set 'b'-'f'")
        if scheme != "transpose_jacobian" and any(v is not None for v in (kp, kd, khd)):
            raise ValueError(f"kp, kd, khd are the transpose-Jacobian scheme's Cartesian gains; scheme "
                             f"{scheme!r} is tuned by gain_set (Table III)")
        if xi is not None and (scheme == "transpose_jacobian" or not (np.isfinite(xi) and xi > 0)):
            raise ValueError(f"xi overrides Table III's xi of the joint schemes and must be finite and > 0, "
                             f"got xi={xi!r} with scheme {scheme!r}")
        if elbow not in (1, -1, 1.0, -1.0):
            raise ValueError(f"elbow must be +1 (q2 > 0) or -1 (q2 < 0), got {elbow!r}")
        for name, v in (("effort_weight", effort_weight), ("saturation_weight", saturation_weight),
                        ("sensor_noise_std", sensor_noise_std)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not (np.isfinite(max_tracking_error) and max_tracking_error > 0):
            raise ValueError(f"max_tracking_error must be finite and > 0 m, got {max_tracking_error!r}")
        self.scheme, self.controller_name, self.gain_set = scheme, controller, gain_set
        self.arm = RrprScara()
        self.mj_model, self.mj_data = self.arm.model, self.arm.data
        if not gravity:
            self.mj_model.opt.gravity[:] = 0.0
        self.gravity_on, self.gravity_compensation = bool(gravity), bool(gravity_compensation)
        p = self.arm.params
        self.path = IsoPath(speed, path_order, t_rest=t_rest)
        self.theta_d = 0.0
        self.elbow = float(elbow)
        self.q_start = self.arm.inverse_kinematics([*self.path.vertices[0], self.theta_d], self.elbow)
        self.inertias = p.equivalent_inertias()
        self.tuning = decoupled_tuning(self.inertias, gain_set, wn=wn, alpha_max=alpha_max,
                                       reach=p.l1 + p.l2, xi=xi)
        self.tau_max = self.tuning.tau_max
        if scheme == "transpose_jacobian":
            t = self.tuning  # rotational gains: joint 4's decoupled gains (not influential)
            self.gains = cartesian_gains(controller, kp, kd, khd, (t.kp[3], t.kd[3], t.khd[3]))
        else:
            self.gains = (self.tuning.kp, self.tuning.kd, self.tuning.khd)
        self.controller = RrprPositionController(scheme, *self.gains, tau_max=self.tau_max, dt=control_dt)
        self._g_comp = self.arm.gravity() if (self.gravity_compensation and self.gravity_on) else np.zeros(4)
        self.actuator_limit = self.tau_max + np.abs(self.arm.gravity())
        self.effort_weight, self.saturation_weight = float(effort_weight), float(saturation_weight)
        self.max_tracking_error = float(max_tracking_error)
        self.sensor_noise_std = float(sensor_noise_std)
        names = ("x", "y", "z", "theta")
        obs_names = (
            *(f"e_{c}" for c in names), *(f"ec_{i}" for i in range(1, 5)),
            *(f"dec_{i}" for i in range(1, 5)), *(f"hdec_{i}" for i in range(1, 5)),
            *(f"q_{i}" for i in range(1, 5)), *(f"dq_{i}" for i in range(1, 5)),
            *(f"tau_c_{i}" for i in range(1, 5)), "v_ref_x", "v_ref_y", "v_ref_z", "phase",
        )
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt,
            n_steps=int(round(self.path.duration / control_dt)), action_mode=action_mode,
            command_names=("tau_1", "tau_2", "tau_3", "tau_4"),
            residual_scale=0.1 * self.tau_max if residual_scale is None else residual_scale,
            command_scale=self.actuator_limit if command_scale is None else command_scale,
            command_limit=self.actuator_limit, obs_names=obs_names, render_mode=render_mode,
            metrics_every_substep=metrics_every_substep, task=task, action_delay=action_delay,
        )
        self._paper_path = self.path
        self._obs_scale = np.concatenate([
            [_E_SCALE] * 8, [_DE_SCALE] * 4, [_HE_SCALE] * 4, [1.0] * 8, self.command_scale,
            [self.path.speed] * 3, [1.0],
        ])
        self.metrics = EpisodeMetrics(self.metrics_dt, ("x", "y", "z"), self.command_names)
        self._e = np.zeros(4)
        self._e_true = np.zeros(3)
        self._q, self._qdot = self.q_start.copy(), np.zeros(4)

    # ---- reference --------------------------------------------------------------
    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """x_d(t) = [x, y, z, theta] and its velocity."""
        pos, vel = self.path(t)
        return np.array([*pos, self.theta_d]), np.array([*vel, 0.0])

    def tracking_error(self, t: float) -> np.ndarray:
        """True translational error x_d(t) - x of point E (m), from MuJoCo's site."""
        return self.path(t)[0] - self.arm.end_effector_position()

    # ---- scenario hooks -----------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        return {"speed": float(rng.uniform(*BENCHMARK_SPEED)),
                "payload": float(rng.uniform(*BENCHMARK_PAYLOAD)),
                "path_order": BENCHMARK_PATH_ORDERS[int(rng.integers(len(BENCHMARK_PATH_ORDERS)))]}

    def _scenario_reset(self, options: dict) -> None:
        c = self.task_conditions
        if c:  # the path starts at A' in either order, so q_start holds
            self.path = IsoPath(c["speed"], c["path_order"], t_rest=self.path.t_rest)
        else:
            self.path = self._paper_path
        self.n_steps = int(round(self.path.duration / self.control_dt))
        payload = c.get("payload", 0.0)
        if payload != self.arm.payload:  # the paper task never touches the model
            self.arm.set_payload(payload)
        self.arm.set_joint_state(self.q_start)
        self.controller.reset()  # at rest on the reference before t = 0
        self.metrics = EpisodeMetrics(self.metrics_dt, ("x", "y", "z"), self.command_names)

    def _scenario_classical_command(self) -> np.ndarray:
        q = self.arm.joint_positions()
        if self.sensor_noise_std > 0:
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, 4)
        self._q, self._qdot = q, self.arm.joint_velocities()
        x_d, _ = self.reference(self.time)
        self._e = x_d - self.arm.forward_kinematics(q)
        if self.scheme == "joint":
            e_q = self.arm.inverse_kinematics(x_d, self.elbow) - q
            return self.controller.command(joint_error=e_q, tau_gravity=self._g_comp)
        return self.controller.command(cartesian_error=self._e, jacobian=self.arm.jacobian(q),
                                       tau_gravity=self._g_comp)

    def _scenario_observation(self) -> np.ndarray:
        c = self.controller
        raw = np.concatenate([
            self._e, c.last_error, c.last_derivative, c.last_half_derivative,
            self._q - self.q_start, self._qdot, self.classical_command,
            self.reference(self.time)[1][:3], [self.time / self.path.duration],
        ])
        return (raw / self._obs_scale).astype(np.float32)

    def _saturated(self, command: np.ndarray) -> np.ndarray:
        return np.abs(command - self._g_comp) >= self.tau_max * (1.0 - 1e-9)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, self.tracking_error(t), command)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        e = self._e_true = self.tracking_error(self.time)
        dt = self.control_dt
        terms = {
            "tracking": -float(e @ e) / _E_SCALE**2 * dt,
            "effort": -self.effort_weight
            * float(np.sum(((command - self._g_comp) / self.tau_max) ** 2)) * dt,
            "saturation": -self.saturation_weight * float(self._saturated(command).sum()) * dt,
        }
        if np.linalg.norm(e) > self.max_tracking_error:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return bool(np.linalg.norm(self._e_true) > self.max_tracking_error)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``tracking_limit``: |x_d - x| > max_tracking_error (the episode ends); ``stroke_limit``:
        the quill at an end of its stroke Q3_RANGE (the end stop)."""
        e = self.tracking_error(self.time)
        q3 = self.arm.joint_positions()[2]
        lo, hi = Q3_RANGE
        return {"tracking_limit": float(np.linalg.norm(e) > self.max_tracking_error),
                "stroke_limit": float(not lo < q3 < hi)}

    def _scenario_info(self) -> dict:
        return {"scheme": self.scheme, "gain_set": self.gain_set, "speed": self.path.speed}

    def _scenario_metrics(self) -> dict:
        out = self.metrics.summary(settle_windows=[(self.path.t_move, np.inf)], settle_band=SETTLING_BAND)
        t, e, _ = self.metrics.arrays()
        sat = self.metrics.saturation_times(self.tau_max, offset=self._g_comp)
        norm = np.linalg.norm(e, axis=1) if len(t) else np.zeros(1)
        moving = t < self.path.t_move if len(t) else np.zeros(1, bool)
        out.update({
            "settling_band": SETTLING_BAND,
            "e_norm_max": float(norm.max()),  # max |x_d - x| over the episode (m)
            "e_norm_rms": float(np.sqrt(np.mean(norm**2))),
            "e_norm_max_path": float(norm[moving].max()) if moving.any() else 0.0,  # while moving
            "e_norm_rms_path": float(np.sqrt(np.mean(norm[moving] ** 2))) if moving.any() else 0.0,
            "saturation_time": float(sat.max()),
            **{f"{n}_sat_time": float(s) for n, s in zip(self.command_names, sat, strict=True)},
        })
        return out

    def _render_camera(self):
        return "overview"
