"""PuuContact-v0: the 3-PUU translational parallel robot under KD / KDHD / KDHDc impedance control."""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.cartesian import (
    ERROR_DERIVATIVES,
    PUU_COMPARISONS,
    PUU_CONTROLLERS,
    CartesianImpedanceController,
    puu_gains,
    rotation_z,
)
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.core.validation import check_choice, check_time_steps
from fo_envs.envs.puu.model import TOOL_OFFSET, TOOL_RADIUS, ContactSurface, PuuParams, PuuRobot

CASES = ("A", "B", "C", "contact")
#: per case: stiffness diagonal in P (N/m), external force in W (N), rotation of P about z (deg)
CASE_DEFAULTS = {
    "A": ((1e3, 1e3, 1e3), (0.0, 0.0, 0.0), 0.0),
    "B": ((2e4, 2e4, 1e3), (100.0, 100.0, 100.0), 0.0),
    "C": ((1e3, 2e4, 2e4), (0.0, 100.0, 100.0), 45.0),
    "contact": ((2e4, 2e4, 1e3), (0.0, 0.0, 0.0), 0.0),
}
AXES = ("x", "y", "z")
# Observation scales (each entry is divided by its scale to be of order one)
_E_SCALE = 1e-2  # m
_DE_SCALE = 0.1  # m/s
_HE_SCALE = 2e-2  # m s^-1/2
_X_SCALE = 0.1  # m
_XDOT_SCALE = 0.2  # m/s

# task="benchmark" (case A): the ranges of the conditions drawn per episode (uniform; reasons in
# docs/puu.md, "Benchmark task"). The paper's case A (0.1, 0.1, 0.1) m in 0.5 s is a corner of them.
#: m, on each axis: the approach/depart move from home (the paper's is the corner (0.1, 0.1, 0.1))
BENCHMARK_DISPLACEMENT = 0.1
#: m: the shortest move drawn (shorter ones are redrawn: the 2 % settling band would be sub-mm)
BENCHMARK_MIN_DISTANCE = 0.05
BENCHMARK_T_RAMP = (0.5, 1.0)  # s, Table 3's two ramp times
BENCHMARK_T_STOP = (1.5, 3.0)  # s, up to the paper's 3 s; settling takes < 0.4 s (Table 3)
#: kg on the platform (m_mp = 5 kg), unknown to the gravity compensation and to the gains
BENCHMARK_PAYLOAD = (0.0, 0.5)


class PuuContactEnv(ControlledEnv, EzPickle):
    """3-PUU parallel robot under KD / KDHD / KDHDc impedance control (Bruzzone et al. 2022).

    The default episode is the paper's case A, comparison I: the platform's reference
    moves at constant velocity by (0.1, 0.1, 0.1) m in ``t_ramp`` = 0.5 s, stops 3 s,
    returns in 0.5 s and stops 3 s (7 s), with isotropic k = 1e3 N/m, Ts = 5 ms, n = 10.
    ``case="B"``: constant reference, force [100, 100, 100] N on the platform from t = 0,
    k = (2e4, 2e4, 1e3) N/m. ``case="C"``: force [0, 100, 100] N, k = (1e3, 2e4, 2e4) N/m
    in a principal frame rotated 45 deg about z (eq. 25). ``case="contact"`` (beyond the
    paper): the reference goes 5 cm down and back (k = (2e4, 2e4, 1e3) N/m) while a
    5e4 N/m surface 2 cm below the tool stops the platform; ``surface_*`` keywords set its
    stiffness, damping, position and (tilted) normal. The action is a residual motor
    force added to the classical command (``action_mode="residual"``) or the whole
    force (``"direct"``).

    ## Arguments (the benchmark's; the others in docs/puu.md)

    * ``task``: ``"paper"`` (default), the case's one episode; ``"benchmark"`` (case A only), an
      episode drawn at ``reset(seed=...)`` (Starting State); ``displacement``, ``t_ramp``,
      ``t_stop`` and ``duration`` must then keep their defaults (the benchmark draws them).
    * ``action_delay``: control periods (5 ms each) between a command and its application (0).
    * ``sensor_noise_std``: std (m) of Gaussian noise on the three measured slider positions the
      controller (and the observation) sees; 0 by default (the paper's encoders are noise-free).

    ## Starting State

    At rest at home (the reference's start). Benchmark task (uniform draws): the move's three
    components each in [-0.1, 0.1] m (at least 5 cm long), t_ramp 0.5-1 s, t_stop 1.5-3 s, a
    payload of 0-0.5 kg on the platform that the gravity compensation does not know; in the reset
    info's ``"conditions"``, not in the observation.

    ## Episode End

    Truncation at the duration: 2 (t_ramp + t_stop), 7 s in case A (4-8 s in the benchmark), 3 s in
    cases B and C. Termination when the error exceeds ``max_tracking_error`` or the simulation
    diverges.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``tracking_limit``: the true error exceeds ``max_tracking_error`` on an axis (the step that
    terminates); ``force_peak``: a motor's force net of gravity compensation over
    ``force_peak_limit`` (50 N, the reward's limit; Table 3's peaks are 8-50 N, the paper's 100 N
    loads of cases B and C exceed it by design); ``saturation``: a motor at ``force_limit`` (never
    without one: the paper leaves saturation out, Section 6).

    ## Action space (Box(-1, 1, (3,)))

    | i | actuator | residual mode: force added | direct mode: force |
    |---|---|---|---|
    | 0-2 | slider i+1 (along +z) | ``residual_scale[i] * a_i`` (N) | ``command_scale[i] * a_i`` (N) |

    ## Observation space (Box(-inf, inf, (22,)), float32)

    | i | name | meaning | unit / scale |
    |---|---|---|---|
    | 0-2 | e_x, e_y, e_z | x_d - x(q) | m / 0.01 |
    | 3-5 | de_* | the controller's first derivative of the error | m/s / 0.1 |
    | 6-8 | hde_* | half derivative of the error (GL, n = 10) | m s^-1/2 / 0.02 |
    | 9-11 | x, y, z | platform position minus the home position | m / 0.1 |
    | 12-14 | dx, dy, dz | platform velocity J_p^-1 qdot | m/s / 0.2 |
    | 15-17 | tau_c_1..3 | classical motor force minus gravity compensation | N / command_scale |
    | 18-20 | v_ref_x,y,z | reference velocity | m/s / 0.2 |
    | 21 | phase | t / episode duration | 1 |

    ## Reward

    ``impedance = -|x - x_imp|^2 / (1 mm)^2 * Ts`` with x_imp = x_d + K^-1 F_ext, the
    position the commanded stiffness should give (x_d in free motion);
    ``effort = -effort_weight * sum_i ((tau_i - tau_g,i) / effort_scale)^2 * Ts``;
    ``force_peak = -peak_weight * sum_i max(0, |tau_i - tau_g,i| - force_peak_limit) / effort_scale * Ts``;
    ``safety = -100`` when the error exceeds ``max_tracking_error`` (the episode ends).

    ## Version History

    * v0: initial version.
    * v0: task, action_delay, sensor_noise_std and info['cost'] added; the default (paper) episode
      is unchanged.
    """

    def __init__(
        self,
        controller: str = "kdhd",
        case: str = "A",
        comparison: str = "I",
        action_mode: str = "residual",
        stiffness=None,
        external_force=None,
        principal_rotation_deg: float | None = None,
        t_ramp: float = 0.5,
        t_stop: float = 3.0,
        displacement=None,
        duration: float | None = None,
        error_derivative: str = "backward",
        control_dt: float = 0.005,
        physics_dt: float = 0.0005,
        filter_order: int = 10,
        leg_model: str = "point",
        base_angles_deg=(240.0, 120.0, 0.0),
        sliders_above: bool = True,
        residual_scale=5.0,
        command_scale=100.0,
        effort_scale: float = 20.0,
        effort_weight: float = 0.1,
        peak_weight: float = 1.0,
        force_peak_limit: float = 50.0,
        max_tracking_error: float = 0.2,
        force_limit=None,
        surface_stiffness: float | None = None,
        surface_damping: float = 50.0,
        surface_point=None,
        surface_normal=(0.0, 0.0, 1.0),
        metrics_every_substep: bool = False,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
        sensor_noise_std: float = 0.0,
    ):
        EzPickle.__init__(
            self, controller, case, comparison, action_mode, stiffness, external_force,
            principal_rotation_deg, t_ramp, t_stop, displacement, duration, error_derivative,
            control_dt, physics_dt, filter_order, leg_model, base_angles_deg, sliders_above,
            residual_scale, command_scale,
            effort_scale, effort_weight, peak_weight, force_peak_limit, max_tracking_error,
            force_limit, surface_stiffness, surface_damping, surface_point, surface_normal,
            metrics_every_substep, render_mode, task, action_delay, sensor_noise_std,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_choice("controller", controller, PUU_CONTROLLERS)
        check_choice("case", case, CASES)
        check_choice("comparison", comparison, tuple(PUU_COMPARISONS))
        check_choice("error_derivative", error_derivative, ERROR_DERIVATIVES)
        for name, v in (("t_ramp", t_ramp), ("t_stop", t_stop), ("effort_scale", effort_scale),
                        ("max_tracking_error", max_tracking_error), ("force_peak_limit", force_peak_limit)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name, v in (("effort_weight", effort_weight), ("peak_weight", peak_weight)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not np.isfinite(sensor_noise_std) or sensor_noise_std < 0:
            raise ValueError(f"sensor_noise_std must be finite and >= 0 m, got {sensor_noise_std!r}")
        if task == "benchmark":
            if case != "A":
                raise ValueError(f"task='benchmark' is defined for case 'A' (valid: 'A'), got case {case!r}")
            fixed = [k for k, v in (("displacement", displacement), ("duration", duration)) if v is not None]
            fixed += [k for k, v, v0 in (("t_ramp", t_ramp, 0.5), ("t_stop", t_stop, 3.0)) if v != v0]
            if fixed:
                raise ValueError(f"task='benchmark' draws the motion itself; leave {', '.join(fixed)} "
                                 "at the default (or use task='paper' to set them)")
        self.sensor_noise_std = float(sensor_noise_std)
        k0, f0, rot0 = CASE_DEFAULTS[case]
        self.controller_name = controller
        self.case = case
        self.comparison = comparison
        k_in = k0 if stiffness is None else stiffness
        self.stiffness = np.broadcast_to(np.asarray(k_in, float), (3,)).copy()
        self.external_force = np.broadcast_to(
            np.asarray(f0 if external_force is None else external_force, float), (3,)).copy()
        if not np.all(np.isfinite(self.external_force)):
            raise ValueError(f"external_force must be finite (N), got {external_force!r}")
        rot_in = rot0 if principal_rotation_deg is None else principal_rotation_deg
        self.principal_rotation_deg = float(rot_in)
        rotation = (None if self.principal_rotation_deg == 0.0
                    else rotation_z(np.deg2rad(self.principal_rotation_deg)))
        # the contact surface (issue item 4): on by default in case "contact", else if given
        if surface_stiffness is None and case == "contact":
            surface_stiffness = 5e4
        self.surface = None
        if surface_stiffness is not None:
            home_tip = PuuParams().z_home - TOOL_OFFSET - TOOL_RADIUS
            point = (0.0, 0.0, home_tip - 0.02) if surface_point is None else tuple(map(float, surface_point))
            self.surface = ContactSurface(stiffness=float(surface_stiffness), damping=float(surface_damping),
                                          point=point, normal=tuple(map(float, surface_normal)))
            self.surface.validate()
        self.robot = PuuRobot(PuuParams(leg_model=leg_model, b_angles_deg=tuple(map(float, base_angles_deg)),
                                        sliders_above=bool(sliders_above)),
                              physics_dt=physics_dt, surface=self.surface)
        self.mj_model, self.mj_data = self.robot.model, self.robot.data
        gains = puu_gains(controller, comparison, k=self.stiffness, m=self.robot.params.m_mp,
                          rotation=rotation)
        self.gains = gains
        self.controller = CartesianImpedanceController(
            gains, dt=control_dt, n=filter_order, error_derivative=error_derivative)
        k_world = gains.matrices()[0]
        #: the displacement the commanded stiffness gives under the external force, K^-1 F
        self.commanded_displacement = np.linalg.solve(k_world, self.external_force)
        self._k_world = k_world
        self._k_inv = np.linalg.inv(k_world)
        x0 = self.robot.x_home
        if case in ("A", "contact"):
            if displacement is None:
                displacement = (0.1, 0.1, 0.1) if case == "A" else (0.0, 0.0, -0.05)
            self.reference = GoReturnSetpoint(x0, [np.asarray(displacement, float)], t_ramp, t_stop, 0.0)
            total = self.reference.duration if duration is None else float(duration)
        else:
            self.reference = GoReturnSetpoint(x0, [np.zeros(3)], t_ramp, t_stop, 0.0)
            total = 3.0 if duration is None else float(duration)
        if not np.isfinite(total) or total <= 0:
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        self.duration = total
        self.paper_reference, self.paper_duration = self.reference, total  # the benchmark draws its own
        self.effort_scale = float(effort_scale)
        self.effort_weight = float(effort_weight)
        self.peak_weight = float(peak_weight)
        self.force_peak_limit = float(force_peak_limit)
        self.max_tracking_error = float(max_tracking_error)
        obs_names = (
            *(f"e_{c}" for c in AXES), *(f"de_{c}" for c in AXES), *(f"hde_{c}" for c in AXES),
            *AXES, *(f"d{c}" for c in AXES), *(f"tau_c_{i}" for i in (1, 2, 3)),
            *(f"v_ref_{c}" for c in AXES), "phase",
        )
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt, n_steps=int(round(total / control_dt)),
            action_mode=action_mode, command_names=("tau_1", "tau_2", "tau_3"),
            residual_scale=residual_scale, command_scale=command_scale, command_limit=force_limit,
            obs_names=obs_names, render_mode=render_mode, metrics_every_substep=metrics_every_substep,
            task=task, action_delay=action_delay,
        )
        self._obs_scale = np.concatenate([
            [_E_SCALE] * 3, [_DE_SCALE] * 3, [_HE_SCALE] * 3, [_X_SCALE] * 3, [_XDOT_SCALE] * 3,
            self.command_scale, [_XDOT_SCALE] * 3, [1.0],
        ])
        self._new_metrics()
        self._e = self._de = self._hde = self._x = self._xdot = np.zeros(3)
        self._tau_g = np.zeros(3)
        self._e_true = np.zeros(3)

    def _new_metrics(self) -> None:
        self.metrics = EpisodeMetrics(self.metrics_dt, AXES, self.command_names)
        self._pos: list[np.ndarray] = []
        self._fc: list[np.ndarray] = []

    # ---- scenario hooks -----------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        """The benchmark's case-A episode (the class docstring's Starting State; docs/puu.md)."""
        while True:  # redraw a move shorter than BENCHMARK_MIN_DISTANCE (6.5 % of the draws)
            d = rng.uniform(-BENCHMARK_DISPLACEMENT, BENCHMARK_DISPLACEMENT, 3)
            if np.linalg.norm(d) >= BENCHMARK_MIN_DISTANCE:
                break
        out = {f"d{c}": float(v) for c, v in zip(AXES, d, strict=True)}
        out["t_ramp"] = float(rng.uniform(*BENCHMARK_T_RAMP))
        out["t_stop"] = float(rng.uniform(*BENCHMARK_T_STOP))
        out["payload"] = float(rng.uniform(*BENCHMARK_PAYLOAD))
        return out

    def _scenario_reset(self, options: dict) -> None:
        c = self.task_conditions
        if c:  # benchmark: this episode's move and payload
            move = np.array([c["dx"], c["dy"], c["dz"]])
            self.reference = GoReturnSetpoint(self.robot.x_home, [move], c["t_ramp"], c["t_stop"], 0.0)
            self.duration = self.reference.duration
        else:
            self.reference, self.duration = self.paper_reference, self.paper_duration
        self.n_steps = int(round(self.duration / self.control_dt))
        self.robot.set_payload(c.get("payload", 0.0))
        self.robot.set_platform_position(self.reference(0.0)[0])
        self.robot.apply_force(self.external_force)
        self.controller.reset()
        self._new_metrics()

    def _scenario_classical_command(self) -> np.ndarray:
        q, qdot = self.robot.slider_positions(), self.robot.slider_velocities()
        if self.sensor_noise_std > 0:  # the encoders' reading; the velocities stay the true ones
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, 3)
        x = self.robot.forward_kinematics(q)
        jac_inv = np.linalg.inv(self.robot.jacobian(x))  # dx/dq: J_p^-T = (J_p^-1)^T
        x_d, v_d, _ = self.reference(self.time)
        self._x, self._xdot = x, jac_inv @ qdot
        self._e = x_d - x
        self._de = v_d - self._xdot
        self._tau_g = self.robot.gravity_compensation(x)
        tau = self.controller.command(self._e, self._de, jac_inv, self._tau_g)
        self._hde = self.controller.last_half_derivative
        return tau

    def _scenario_observation(self) -> np.ndarray:
        raw = np.concatenate([
            self._e, self._de, self._hde, self._x - self.robot.x_home, self._xdot,
            self.classical_command - self._tau_g, self.reference(self.time)[1], [self.time / self.duration],
        ])
        return (raw / self._obs_scale).astype(np.float32)

    def tracking_error(self, t: float) -> np.ndarray:
        """True error x_d(t) - x of the platform centre (m), from MuJoCo's site."""
        return self.reference(t)[0] - self.robot.platform_position()

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        # efforts net of the gravity compensation, as the paper reports them (Section 5.1)
        self.metrics.add(t, self.tracking_error(t), command - self._tau_g)
        self._pos.append(self.robot.platform_position())
        self._fc.append(self.robot.contact_force())

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        e = self._e_true = self.tracking_error(self.time)
        # x_imp - x, with x_imp = x_d + K^-1 (F_applied + F_contact): the commanded impedance
        f_c = self.robot.contact_force()
        dev = e + self.commanded_displacement + (self._k_inv @ f_c if f_c.any() else 0.0)
        net = (command - self._tau_g) / self.effort_scale
        over = np.maximum(0.0, np.abs(command - self._tau_g) - self.force_peak_limit) / self.effort_scale
        terms = {
            "impedance": -float(dev @ dev) / 1e-6 * self.control_dt,
            "effort": -self.effort_weight * float(net @ net) * self.control_dt,
            "force_peak": -self.peak_weight * float(over.sum()) * self.control_dt,
        }
        if np.abs(e).max() > self.max_tracking_error:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return bool(np.abs(self._e_true).max() > self.max_tracking_error)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``tracking_limit`` (error over ``max_tracking_error``), ``force_peak`` (a motor's force net
        of gravity compensation over ``force_peak_limit``), ``saturation`` (a motor at ``force_limit``).
        The paper bounds none of them (Section 6); the limits are this env's keywords."""
        net = np.abs(command - self._tau_g)
        return {"tracking_limit": float(np.abs(self._e_true).max() > self.max_tracking_error),
                "force_peak": float(net.max() > self.force_peak_limit),
                "saturation": float(self._saturated(command))}

    def _scenario_metrics(self) -> dict:
        """Table 3's indices per axis and actuator, plus the steady-state displacement."""
        band = 0.02 * float(np.abs(self.reference.displacements[0]).max()) if self.case == "A" else None
        windows = self.reference.rest_windows() if self.case == "A" else ()
        out = self.metrics.summary(settle_windows=windows, settle_band=band)
        t, e, _ = self.metrics.arrays()
        out["e_tot"] = out["ice"]  # eq. 23
        if band is not None:  # Table 3: after phase 1, per axis
            for c in AXES:
                ts = self.metrics.settling_times(c, windows, band)
                out[f"t_s_{c}"], out[f"t_s_{c}_return"] = float(ts[0]), float(ts[1])
        # steady state: mean displacement from the reference over the last 10 % of the episode
        n_tail = max(1, len(t) // 10)
        disp = -e[-n_tail:].mean(axis=0)
        if self.surface is not None:
            fc = np.array(self._fc)
            n = self.surface.unit_normal()
            out["contact_force_max"] = float(np.linalg.norm(fc, axis=1).max()) if len(fc) else 0.0
            # end of the hold (last 10 % of the first stop): force against the impedance's
            tr, ts = self.reference.t_mov, self.reference.t_stop
            hold = (t >= tr + 0.9 * ts) & (t < tr + ts)
            if hold.any():
                pos = np.array(self._pos)[hold]
                x_d = np.array([self.reference(ti)[0] for ti in t[hold]])
                out["contact_force_hold"] = float((fc[hold] @ n).mean())
                out["contact_force_impedance_hold"] = float(((pos - x_d) @ self._k_world.T @ n).mean())
        for i, c in enumerate(AXES):
            out[f"x_ss_{c}"] = float(disp[i])
            out[f"x_ss_commanded_{c}"] = float(self.commanded_displacement[i])
        if band is not None:
            out["settling_band"] = band
        return out

    def _scenario_info(self) -> dict:
        info = {"case": self.case}
        if self.surface is not None:
            info["contact_force"] = self.robot.contact_force()
        return info

    def _render_camera(self):
        return "overview"
