"""VacuumGripperGrasp-v0: carry an object with Polypus as fast as the suction allows."""

from __future__ import annotations

import mujoco
import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.vacuum import VACUUM_CONTROLLERS, MVFShortestTimeController, shortest_duration
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import settling_time
from fo_envs.core.validation import check_choice, check_time_steps
from fo_envs.envs.vacuum.cases import (
    BOX_MASS,
    PRISM_MASS,
    PRISM_SIZE,
    case_grasp,
    case_shape,
    planar_profile,
    prism_grasps,
    trapezoid_wrap_grasp,
    warehouse_chain_loads,
    warehouse_path,
    warehouse_profile,
)
from fo_envs.envs.vacuum.geometry import CUP_CAPACITY, PHALANX_LENGTH
from fo_envs.envs.vacuum.model import PAD_RADIUS, SimParams, VacuumGripperSim
from fo_envs.envs.vacuum.mvf import Grasp, MVFProblem
from fo_envs.envs.vacuum.trajectory import PiecewiseAccelerationLaw, planar_state_loads

#: Case I box, Case II trapezoid (the pose that fits its faces, cases.trapezoid_wrap_grasp),
#: Case III sphere, Section 5's prism
ENV_CASES = ("box", "trapezoid", "sphere", "prism")
#: Section 5's grasp locations on the prism (cases.prism_grasps); the box and the sphere
#: have the paper's one grasp each
GRASP_LOCATIONS = (1, 2, 3, 4, 5)
DEFAULT_DURATION = {"box": 1.2, "trapezoid": 1.2, "sphere": 1.2, "prism": 4.0}  # s: the carry, then the hold
#: task="benchmark": the object's mass as a factor of the nominal, and its friction coefficient
#: (both hidden from the controller, which plans for the nominal object); docs/vacuum.md
BENCHMARK_RANGES = {"mass_factor": (0.8, 1.2), "mu": (0.45, 0.8)}
#: the planar cases' target angles (deg, one drawn per episode; the baseline replans T* for it)
BENCHMARK_THETA_F_DEG = (60.0, 75.0, 90.0, 105.0, 120.0)
GOAL_BAND = np.radians(1.0)  # rad: settled within 1 degree of the goal
_OMEGA_SCALE = 5.0  # rad/s
_ALPHA_SCALE = 60.0  # rad/s^2


class VacuumGripperGraspEnv(ControlledEnv, EzPickle):
    """Polypus (two extended fingers, 6 cups) rotates the Case I box (61 x 50 x 10 cm, 5 kg)
    by ``theta_f`` about C, 0.40 m above G, then holds it (Maggi, Mantriota & Reina 2022).
    ``case="trapezoid"``: Case II, both fingers bent 45 degrees onto the sides, 5 kg.
    ``case="sphere"``: Case III, four fingers (12 cups) closed on a sphere of
    ``sphere_radius`` (default 4L), 10 kg, C 0.30 m above the palm.
    ``case="prism"``: Section 5's pick-and-place of the 68 x 136 x 68 cm prism (5 kg) held
    at ``grasp_location`` 1..5 (default 3) along A-B (reach 1 m), B-C (180 degrees about the
    robot 2 m away), C-D (90 degrees of the wrist 1 m away), 20/50/30 % of the duration.

    The classical controller (``mvf_shortest``) runs the paper's piecewise-constant-
    acceleration law (T_1 = T/3, T_2 = 2T/3; for the prism one law per leg, each on its
    joint) with the shortest T whose peak MVF is within the cup's capacity divided by
    ``safety_factor``, and the vacuum at capacity. The MuJoCo simulation
    (``model.VacuumGripperSim``) drops the object if the vacuum is too weak. The episode is
    ``duration`` s (default 1.2 s, prism 4 s): the carry, then the hold. For the prism the
    action's alpha drives the joint of the leg under way (m/s^2 for the reach, rad/s^2 for
    the hinges), the other joints keep the plan; theta, omega, e_theta below are the path's
    mean progress, that joint's speed and the mean |1 - q_k / q_F,k|.

    ## Action space (Box(-1, 1, (2,)))

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0 | alpha: angular acceleration (rad/s^2) | ``residual_scale[0] a_0`` | ``command_scale[0] a_0`` |
    | 1 | F_v: vacuum per cup (N), in [0, capacity] | ``residual_scale[1] a_1`` | ``command_scale[1] a_1`` |

    ## Observation space (Box(-inf, inf, (12,)), float32)

    | i | name | meaning | scale |
    |---|---|---|---|
    | 0 | theta | gripper angle | / theta_f |
    | 1 | omega | angular velocity | / 5 rad/s |
    | 2 | e_theta | theta_f - theta | / theta_f |
    | 3 | phase | t / duration | 1 |
    | 4 | fv | last applied F_v | / capacity |
    | 5 | mvf | the model's MVF now (theta, omega, classical alpha) | / capacity |
    | 6 | margin | (capacity - mvf) | / capacity |
    | 7 | slip | largest slip of a cup along the face so far | / slip_limit |
    | 8 | gap | largest cup gap from the face | / seal_gap |
    | 9 | sealed | fraction of cups still sealed | 1 |
    | 10 | alpha_c | classical alpha | / 60 rad/s^2 |
    | 11 | fv_c | classical F_v | / capacity |

    ## Reward

    ``goal = -goal_weight |theta_f - theta| / theta_f dt`` (reach the pose fast),
    ``vacuum = -effort_weight (F_v / capacity)^2 dt``, ``loss = -loss_penalty`` on the step
    the object is lost (slipped ``slip_limit`` or every seal gone); the episode then ends.

    ## Arguments (the task; the others are in docs/vacuum.md)

    * ``task``: ``"paper"`` (default, the paper's case) or ``"benchmark"`` (below).
    * ``action_delay``: control periods (10 ms each) between a command and its application (0).
    * ``sensor_noise_std``: Gaussian noise on the joint positions the controller measures (rad;
      the prism's reach in m), in the observation's theta and e_theta too (0).

    ## Starting State

    The object held at rest, every cup sealed, the gripper at theta = 0. ``task="benchmark"``
    draws per episode (``BENCHMARK_RANGES``): the object's mass (0.8-1.2 x the nominal) and
    friction (0.45-0.8), both hidden (the baseline and the observation's MVF use the nominal
    object), and, for the planar cases, the target angle (``BENCHMARK_THETA_F_DEG``: 60-120
    degrees in 15-degree steps), for which the baseline replans its T*. The case, the cup and
    the grasp location rebuild the model: keyword arguments only.

    ## Episode End

    Truncated at ``duration``; terminated when the object is lost. Each step's
    ``info["cost"]``: ``dropped`` (the step the object is lost) plus ``seal_lost`` (some cup
    off the face); the episode's metrics sum them.

    ## Version History

    * v0: initial version.
    * v0: task, action_delay, sensor_noise_std and info['cost'] added; the default (paper)
      episode is unchanged. With ``randomize_mass``/``randomize_mu`` the observation's MVF is
      now the controller's nominal model's (it showed the hidden object); the metrics' MVF is
      the real object's.
    """

    def __init__(
        self,
        controller: str = "mvf_shortest",
        action_mode: str = "residual",
        case: str = "box",
        mu: float = 0.6,
        mass: float | None = None,
        cup: str = "30mm",
        grasp_location: int | None = None,
        sphere_radius: float = 4 * PHALANX_LENGTH,
        theta_f_deg: float | None = None,
        safety_factor: float = 1.0,
        duration: float | None = None,
        control_dt: float = 0.01,
        physics_dt: float = 5e-4,
        residual_scale=(20.0, 10.0),
        command_scale=(60.0, 60.0),
        goal_weight: float = 1.0,
        effort_weight: float = 0.1,
        loss_penalty: float = 100.0,
        randomize_mass: float = 0.0,
        randomize_mu: float = 0.0,
        sensor_noise_std: float = 0.0,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, controller=controller, action_mode=action_mode, case=case, mu=mu, mass=mass, cup=cup,
            grasp_location=grasp_location, sphere_radius=sphere_radius, theta_f_deg=theta_f_deg,
            safety_factor=safety_factor, duration=duration, control_dt=control_dt, physics_dt=physics_dt,
            residual_scale=residual_scale, command_scale=command_scale, goal_weight=goal_weight,
            effort_weight=effort_weight, loss_penalty=loss_penalty, randomize_mass=randomize_mass,
            randomize_mu=randomize_mu, sensor_noise_std=sensor_noise_std, render_mode=render_mode,
            task=task, action_delay=action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_choice("controller", controller, VACUUM_CONTROLLERS)
        check_choice("case", case, ENV_CASES)
        check_choice("cup", cup, tuple(CUP_CAPACITY))
        self.prism = case == "prism"
        if self.prism:
            grasp_location = 3 if grasp_location is None else grasp_location
            check_choice("grasp_location", grasp_location, GRASP_LOCATIONS)
            if theta_f_deg is not None:
                raise ValueError("theta_f_deg applies to case='box', 'trapezoid' or 'sphere'; "
                                 "the prism's path A-B-C-D is fixed (Section 5)")
        elif grasp_location is not None:
            raise ValueError(f"grasp_location applies to case='prism' only (valid: {GRASP_LOCATIONS}); "
                             f"case={case!r} has the paper's one grasp")
        theta_f_deg = 90.0 if theta_f_deg is None else theta_f_deg
        duration = DEFAULT_DURATION[case] if duration is None else duration
        self.case, self.grasp_location = case, grasp_location
        self.sphere_radius = float(sphere_radius)
        grasp, self.radius = self._nominal_grasp(mass)  # radius: |G - C|, None for the prism
        mass = grasp.mass
        for name, v in (("mu", mu), ("mass", mass), ("theta_f_deg", theta_f_deg), ("duration", duration),
                        ("safety_factor", safety_factor), ("sphere_radius", sphere_radius)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name, v in (("randomize_mass", randomize_mass), ("randomize_mu", randomize_mu)):
            if not (0.0 <= v < 1.0):
                raise ValueError(f"{name} must be a fraction in [0, 1), got {v!r}")
        for name, v in (("goal_weight", goal_weight), ("effort_weight", effort_weight),
                        ("loss_penalty", loss_penalty), ("sensor_noise_std", sensor_noise_std)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        self.controller_name, self.cup = controller, cup
        self.mu_nominal, self.mass_nominal = float(mu), float(mass)
        self._inertia_nominal = grasp.inertia
        self.capacity = CUP_CAPACITY[cup]
        self.theta_f = float(np.radians(theta_f_deg))
        self.duration = float(duration)
        self.goal_weight, self.effort_weight = float(goal_weight), float(effort_weight)
        self.loss_penalty = float(loss_penalty)
        self.randomize_mass, self.randomize_mu = float(randomize_mass), float(randomize_mu)
        self.sensor_noise_std = float(sensor_noise_std)
        self.safety_factor = float(safety_factor)
        # the controller's model of the object (the nominal one); the object really carried may
        # differ (randomize_*, task="benchmark"): its own problem then gives the metrics' MVF
        self.problem = self.object_problem = MVFProblem(grasp, mu)
        self._plans: dict[float, tuple[float, PiecewiseAccelerationLaw]] = {}  # theta_f -> (T*, law)
        self._plan_grid = 3 * float(control_dt)  # the law's jumps on control instants

        if self.prism:
            # the path's jumps fall anywhere in a control period: the controller holds the
            # law's mean acceleration over each period, so T is searched on the control grid
            def peak(t_move: float) -> float:
                return float(np.max(warehouse_profile(self.problem, t_move / 30, t_move)[1]))

            self.move_time = shortest_duration(peak, self.capacity / safety_factor, t_min=0.3,
                                               grid=control_dt)
            self.law = warehouse_path(self.move_time)
            period = control_dt
        else:
            self.move_time, self.law = self._plan(self.theta_f)
            period = None  # the law's jumps fall on control instants
        if self.move_time >= self.duration:
            raise ValueError(f"the carry needs {self.move_time:.2f} s >= duration {self.duration} s")
        self.controller = MVFShortestTimeController(self.law, self.capacity, period=period)
        shape = ("box", PRISM_SIZE) if self.prism else case_shape(case, sphere_radius)
        self.sim = VacuumGripperSim(grasp, self.radius, shape, mu, SimParams(physics_dt=physics_dt),
                                    path="warehouse" if self.prism else "planar")
        self._q_target = np.atleast_1d(self.law.theta_f).astype(float)
        self.mj_model, self.mj_data = self.sim.model, self.sim.data
        obj = self.mj_model.body("object").id
        # the object as built, restored by every reset before an episode's mass and mu apply
        self._object_nominal = (obj, self.mj_model.body_mass[obj], self.mj_model.body_inertia[obj].copy(),
                                self.mj_model.geom_friction[:, 0].copy())
        self._theta_f_nominal = self.theta_f
        obs_names = ("theta", "omega", "e_theta", "phase", "fv", "mvf", "margin", "slip", "gap", "sealed",
                     "alpha_c", "fv_c")
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt, n_steps=int(round(self.duration / control_dt)),
            action_mode=action_mode, command_names=("alpha", "fv"), residual_scale=residual_scale,
            command_scale=command_scale, command_limit=(1e3, self.capacity), obs_names=obs_names,
            render_mode=render_mode, task=task, action_delay=action_delay,
        )
        self._reset_buffers()

    def _plan(self, theta_f: float) -> tuple[float, PiecewiseAccelerationLaw]:
        """The baseline's plan for a planar rotation to ``theta_f`` (rad): the shortest T on the
        grid of 3 control periods whose peak MVF (the controller's model of the object) is within
        capacity / safety_factor, and its law. Cached: a benchmark episode replans only for a
        target it has not met before (the plan depends on the target alone)."""
        key = float(theta_f)
        if key not in self._plans:
            def peak(t_move: float) -> float:
                law = PiecewiseAccelerationLaw(0.0, key, t_move)
                return planar_profile(self.problem, law, self.radius, t_move * 1.05, t_move / 60).peak

            t_star = shortest_duration(peak, self.capacity / self.safety_factor, grid=self._plan_grid)
            self._plans[key] = (t_star, PiecewiseAccelerationLaw(0.0, key, t_star))
        return self._plans[key]

    def _nominal_grasp(self, mass: float | None) -> tuple[Grasp, float | None]:
        """(grasp, |G - C|) of the case (|G - C| None for the prism)."""
        if self.prism:
            return prism_grasps(PRISM_MASS if mass is None else mass)[self.grasp_location], None
        if self.case == "trapezoid":
            return trapezoid_wrap_grasp(BOX_MASS if mass is None else mass)
        return case_grasp(self.case, mass=mass, radius=self.sphere_radius)

    def _reset_buffers(self) -> None:
        self._rec: list[tuple[float, float, float, float, float]] = []  # t, error, alpha, fv, mvf
        self._fv_last = 0.0
        self._mvf_now = 0.0
        self._lost_step = False
        self._alpha_c = np.zeros(len(self._q_target))  # the classical acceleration of every joint
        self._active = 0  # the joint the action's alpha drives (the leg under way)
        self._q_meas = self.sim.q  # the joint positions the controller last measured

    # ---- scenario hooks -------------------------------------------------------------
    def _scenario_sample_task(self, rng) -> dict:
        """The conditions of one benchmark episode (docs/vacuum.md, "Benchmark task"): the
        object's mass and friction (hidden: the baseline plans for the nominal object) and, for
        the planar cases, the target angle (known: the baseline replans its T* for it)."""
        c = {"mass": float(self.mass_nominal * rng.uniform(*BENCHMARK_RANGES["mass_factor"])),
             "mu": float(rng.uniform(*BENCHMARK_RANGES["mu"]))}
        if not self.prism:
            c["theta_f_deg"] = float(rng.choice(BENCHMARK_THETA_F_DEG))
        return c

    def _scenario_reset(self, options: dict) -> None:
        c = self.task_conditions
        mass, mu = c.get("mass", self.mass_nominal), c.get("mu", self.mu_nominal)
        if self.randomize_mass > 0:
            mass *= self.np_random.uniform(1 - self.randomize_mass, 1 + self.randomize_mass)
        if self.randomize_mu > 0:
            mu *= self.np_random.uniform(1 - self.randomize_mu, 1 + self.randomize_mu)
        if self.task == "benchmark" or self.randomize_mass > 0 or self.randomize_mu > 0:
            self._set_object(mass, mu)  # the paper's episode never touches the model
        theta_f = float(np.radians(c["theta_f_deg"])) if "theta_f_deg" in c else self._theta_f_nominal
        if theta_f != self.theta_f:  # a new target: the baseline's plan for it (cached)
            self.theta_f = theta_f
            self.move_time, self.law = self._plan(self.theta_f)
            self.controller = MVFShortestTimeController(self.law, self.capacity)
            self._q_target = np.atleast_1d(self.law.theta_f).astype(float)
        self.sim.reset()
        self._reset_buffers()

    def _set_object(self, mass: float, mu: float) -> None:
        """The object really carried: restore the model as built, then give the object ``mass``
        (inertia scaled with it) and every contact the friction ``mu``. The controller's model
        (``problem``) stays the nominal object; ``object_problem`` is the real one."""
        obj, m0, i0, f0 = self._object_nominal
        self.mj_model.body_mass[obj], self.mj_model.body_inertia[obj] = m0, i0
        self.mj_model.geom_friction[:, 0] = f0
        g = self.problem.grasp
        if mass == self.mass_nominal and mu == self.mu_nominal:
            self.sim.grasp, self.object_problem = g, self.problem
            return
        grasp = Grasp(g.points, g.normals, mass, self._inertia_nominal * (mass / self.mass_nominal))
        self.object_problem = MVFProblem(grasp, mu)
        self.sim.grasp = grasp
        self.mj_model.body_mass[obj] = mass
        self.mj_model.body_inertia[obj] = np.diag(grasp.inertia)
        self.mj_model.geom_friction[:, 0] = mu

    def _mvf(self, alpha, problem: MVFProblem | None = None) -> float:
        """The MVF at the simulation's joint state with the joints' accelerations, of ``problem``
        (default: the controller's model of the object)."""
        problem = self.problem if problem is None else problem
        if self.prism:
            return problem.solve(*warehouse_chain_loads(self.sim.q, self.sim.qd, alpha)).fv
        alpha = float(np.atleast_1d(alpha)[0])
        return problem.solve(*planar_state_loads(self.sim.theta, self.sim.omega, alpha, self.radius)).fv

    def _error(self) -> float:
        """Distance to the goal: theta_f - theta (rad) for the planar cases; for the prism the
        mean over the three joints of |1 - q_k / q_F,k| (0 at D, 1 at A)."""
        if self.prism:
            return float(np.mean(np.abs(1.0 - self.sim.q / self._q_target)))
        return self.theta_f - self.sim.theta

    def _error_scale(self) -> float:
        return 1.0 if self.prism else self.theta_f

    def _measure(self) -> np.ndarray:
        """The joint positions the controller measures (rad; the prism's reach in m), with
        ``sensor_noise_std`` of Gaussian noise if set."""
        q = self.sim.q
        if self.sensor_noise_std > 0:
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, q.shape)
        return q

    def _scenario_classical_command(self) -> np.ndarray:
        self._q_meas = q = self._measure()
        alpha, fv = self.controller.command(self.time, q if self.prism else float(q[0]),
                                            self.sim.qd if self.prism else self.sim.omega)
        self._alpha_c = np.atleast_1d(alpha).astype(float)
        self._active = self.law.active_leg(self.time) if self.prism else 0
        self._mvf_now = self._mvf(self._alpha_c)
        return np.array([self._alpha_c[self._active], fv])

    def _advance_physics(self, u: np.ndarray, t0: float) -> None:
        fv = float(np.clip(u[1], 0.0, self.capacity))
        alpha = self._alpha_c.copy()
        alpha[self._active] = u[0]  # the action drives the leg under way; the others keep the plan/PD
        cmd = alpha if self.prism else float(alpha[0])
        lost_before = self.sim.lost
        e0, mvf_start = self._error(), self._mvf(alpha, self.object_problem)
        for i in range(self.n_substeps):
            self.sim.step(cmd, fv, t0 + i * self.physics_dt)
        # the MVF (of the object really carried) grows with theta and omega within the period: its
        # end (the left limit of the next jump) is where the peaks sit, so keep the larger end
        self._rec.append((t0, e0, float(u[0]), fv, max(mvf_start, self._mvf(alpha, self.object_problem))))
        self._fv_last = fv
        self._lost_step = self.sim.lost and not lost_before

    def _scenario_observation(self) -> np.ndarray:
        gap, _ = self.sim.cup_offsets()
        s, cap = self.sim.sim, self.capacity
        q = self._q_meas  # what the controller measured
        if self.prism:
            progress = float(np.mean(q / self._q_target))
            speed = float(self.sim.qd[self._active])
            error = float(np.mean(np.abs(1.0 - q / self._q_target)))
        else:
            progress, speed = float(q[0]) / self.theta_f, self.sim.omega
            error = (self.theta_f - float(q[0])) / self.theta_f
        raw = np.array([
            progress, speed / _OMEGA_SCALE, error, self.time / self.duration,
            self._fv_last / cap, self._mvf_now / cap, (cap - self._mvf_now) / cap,
            self.sim.slip / s.slip_limit, float(gap.max()) / s.seal_gap, float(self.sim.sealed.mean()),
            self.classical_command[0] / _ALPHA_SCALE, self.classical_command[1] / cap,
        ])
        return np.nan_to_num(raw, nan=0.0, posinf=10.0, neginf=-10.0).astype(np.float32)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:  # recorded in _advance_physics
        pass

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        dt = self.control_dt
        fv = float(np.clip(command[1], 0.0, self.capacity))
        return {
            "goal": -self.goal_weight * abs(self._error()) / self._error_scale() * dt,
            "vacuum": -self.effort_weight * (fv / self.capacity) ** 2 * dt,
            "loss": -self.loss_penalty if self._lost_step else 0.0,
        }

    def _scenario_terminated(self) -> bool:
        return self.sim.lost

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``dropped``: the object is lost on this step (slipped ``slip_limit``, 10 mm, along the
        face, or every seal gone; the episode then ends); ``seal_lost``: some cup has lost its
        seal (more than ``seal_gap``, 5 mm, off the face: model.SimParams), counted every step
        after. The paper's constraint is that every cup holds: eqs. 11-13 with F_v >= MVF."""
        return {"dropped": float(self._lost_step), "seal_lost": float(not self.sim.sealed.all())}

    def _scenario_info(self) -> dict:
        return {"lost": self.sim.lost, "slip": self.sim.slip, "mvf": self._mvf_now}

    def _scenario_metrics(self) -> dict:
        r = np.array(self._rec) if self._rec else np.zeros((0, 5))
        t, e, alpha, fv, mvf = r.T
        dt = self.control_dt
        ae = np.abs(e)
        band = GOAL_BAND / (np.pi / 2) if self.prism else GOAL_BAND  # prism: 1/90 of the path
        return {
            "duration": float(len(t) * dt),
            "move_time": self.move_time,
            "ise": float((e**2).sum() * dt), "iae": float(ae.sum() * dt),
            "e_max": float(ae.max()) if ae.size else 0.0, "e_mean": float(ae.mean()) if ae.size else 0.0,
            "ice": float((fv**2).sum() * dt),  # integral of the squared vacuum force (N^2 s)
            "effort_max": float(fv.max()) if fv.size else 0.0,
            "alpha_max": float(np.abs(alpha).max()) if alpha.size else 0.0,
            "settling_time": float(settling_time(t, e, 0.0, band)),
            "peak_mvf": float(np.nanmax(mvf)) if mvf.size else 0.0,
            "min_grasp_margin": float(np.nanmin(fv - mvf)) if fv.size else 0.0,
            "slip_distance": float(self.sim.slip),
            "detached": bool(not self.sim.sealed.all()),
            "lost": bool(self.sim.lost),
            "lost_time": float(self.sim.lost_time),
        }

    def _render_camera(self):
        return "side"

    def _render_scene_extras(self, scene) -> None:
        """The cups and fingers (the model has only the 5 mm contact pads): each cup a disc of
        its diameter on its pad, green while sealed, red once its seal is lost; each finger a
        phalanx (PHALANX_LENGTH) behind its cup, along the cup's normal."""
        sim, d = self.sim, self.mj_data
        rot = d.xmat[sim._grip].reshape(3, 3)
        cup_radius = 0.0005 * float(self.cup.removesuffix("mm"))  # "30mm": 30 mm across
        for k, n in enumerate(sim.grasp.normals):
            pad = d.geom_xpos[self.mj_model.geom(f"pad{k}").id]
            n_w = rot @ n  # from the object towards the gripper
            seat = pad + PAD_RADIUS * n_w
            rgba = (0.15, 0.75, 0.3, 1.0) if sim.sealed[k] else (0.9, 0.15, 0.1, 1.0)
            self._scene_add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, rgba, start=pad, end=seat + 0.008 * n_w,
                            width=cup_radius)
            self._scene_add(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, (0.45, 0.45, 0.55, 1.0),
                            start=seat + 0.008 * n_w, end=seat + (0.008 + PHALANX_LENGTH) * n_w, width=0.008)
