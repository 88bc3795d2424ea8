"""VacuumGripperGrasp-v0: carry an object with Polypus as fast as the suction allows."""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from fo_envs.controllers.mvf_shortest_time import MVFShortestTimeController, shortest_duration
from fo_envs.core.contract import ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import settling_time
from fo_envs.envs.vacuum.cases import (
    BOX_MASS,
    PRISM_MASS,
    PRISM_SIZE,
    case_grasp,
    case_shape,
    planar_profile,
    prism_grasps,
    sphere_betas,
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


class VacuumMeasurement(NamedTuple):
    """What the controller measured at the latest sample and what it made of it
    (``VacuumGripperGraspEnv.measurement``)."""

    q: np.ndarray  #: joint positions (rad; the prism's reach in m), with ``sensor_noise_std``
    alpha: np.ndarray  #: the classical acceleration of every joint (rad/s^2; the reach's m/s^2)
    mvf: float  #: the MVF (N) of the controller's model of the object there (NaN: infeasible)


class VacuumGripperGraspEnv(ControlledEnv):
    """Carry an object with Polypus as fast as the suction allows (Maggi, Mantriota & Reina 2022).

    ## Description

    Polypus (two extended fingers, 6 cups) rotates the Case I box (61 x 50 x 10 cm, 5 kg)
    by ``theta_f`` about C, 0.40 m above G, then holds it. ``case="trapezoid"``: Case II,
    both fingers bent 45 degrees onto the sides, 5 kg. ``case="sphere"``: Case III, four
    fingers (12 cups) closed on a sphere of ``sphere_radius`` (default 4L), 10 kg, C 0.30 m
    above the palm. ``case="prism"``: Section 5's pick-and-place of the 68 x 136 x 68 cm
    prism (5 kg) held at ``grasp_location`` 1..5 (default 3) along A-B (reach 1 m), B-C (180
    degrees about the robot 2 m away), C-D (90 degrees of the wrist 1 m away), 20/50/30 % of
    the duration.

    The classical controller (``mvf_shortest``) runs the paper's piecewise-constant-
    acceleration law (eqs. 1-4, T_1 = T/3, T_2 = 2T/3; for the prism one law per leg, each on
    its joint) with the shortest T whose peak MVF (the SOCP of Section 3.3) is within the cup's
    capacity divided by ``safety_factor``, and the vacuum at capacity. The MuJoCo simulation
    (``model.VacuumGripperSim``) drops the object if the vacuum is too weak.

    ## Action Space

    ``Box(-1, 1, (2,), float32)``:

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0 | alpha: angular acceleration (rad/s^2) | ``residual_scale[0] a_0`` | ``command_scale[0] a_0`` |
    | 1 | F_v: vacuum per cup (N), in [0, capacity] | ``residual_scale[1] a_1`` | ``command_scale[1] a_1`` |

    For the prism, alpha drives the joint of the leg under way (``active_joint()``: m/s^2 for
    the reach, rad/s^2 for the hinges); the other joints keep the plan.

    ## Observation Space

    ``Box(-inf, inf, (12,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    capacity: 34 N (``cup="30mm"``) or 56 N (``"40mm"``); slip_limit = 10 mm and seal_gap = 5 mm
    (``model.SimParams``). For the prism, theta, omega and e_theta are the path's mean progress,
    the active joint's speed and the mean |1 - q_k / q_F,k|. ``measurement`` holds what the
    controller measured and computed at the latest sample.

    ## Rewards

    ``goal = -goal_weight |theta_f - theta| / theta_f dt`` (reach the pose fast; prism: the mean
    |1 - q_k / q_F,k|), ``vacuum = -effort_weight (F_v / capacity)^2 dt``, ``loss = -loss_penalty``
    on the step the object is lost (slipped ``slip_limit`` or every seal gone); the episode then
    ends. They sum to the reward (``info["reward_terms"]``).

    ## Starting State

    The object held at rest, every cup sealed, the gripper at theta = 0. ``task="benchmark"``
    draws per episode (``BENCHMARK_RANGES``): the object's mass (0.8-1.2 x the nominal) and
    friction (0.45-0.8), both hidden (the baseline and the observation's MVF use the nominal
    object), and, for the planar cases, the target angle (``BENCHMARK_THETA_F_DEG``: 60-120
    degrees in 15-degree steps), for which the baseline replans its T* (``theta_f``,
    ``move_time``, ``law`` and ``controller`` are the episode's). The case, the cup and the
    grasp location rebuild the model: keyword arguments only; ``reset`` takes no options.

    ## Episode End

    Truncated at ``duration`` (default 1.2 s, prism 4 s: the carry, then the hold); terminated
    when the object is lost.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``dropped`` (the step the object is lost) plus ``seal_lost`` (some cup off the face); the
    episode's metrics sum them.

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction):

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version.
    * v0: task, action_delay, sensor_noise_std and info['cost'] added; the default (paper)
      episode is unchanged. With ``randomize_mass``/``randomize_mu`` the observation's MVF is
      now the controller's nominal model's (it showed the hidden object); the metrics' MVF is
      the real object's.
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (types, NaN, inf, bounds; a sphere the fingers cannot close on, e.g. a
      negative ``sphere_radius``, before the grasp is built; ``theta_f_deg`` with
      ``task="benchmark"``, which draws the target, is refused); ``reset`` refuses options.
      Every episode is bit-identical (tests/envs/test_vacuum_contract.py).
    """

    controllers = ("mvf_shortest",)
    batched = "fo_envs.envs.vacuum.batched:VacuumGripperGraspBatch"
    default_controller = "mvf_shortest"
    command_names = ("alpha", "fv")
    obs_fields = (
        ObsField("theta", "1", "1", "gripper angle / theta_f, measured (prism: mean_k q_k / q_F,k)"),
        ObsField("omega", "rad/s", "5 rad/s", "angular velocity (prism: the active joint's speed)"),
        ObsField("e_theta", "1", "1", "(theta_f - theta) / theta_f, measured "
                 "(prism: mean_k |1 - q_k / q_F,k|)"),
        ObsField("phase", "1", "1", "t / duration"),
        ObsField("fv", "N", "capacity", "F_v applied over the last period (0 at reset)"),
        ObsField("mvf", "N", "capacity", "the controller's model's MVF now (the joint state, the "
                 "classical alpha; 0 where infeasible)"),
        ObsField("margin", "N", "capacity", "capacity - mvf (0 where infeasible)"),
        ObsField("slip", "m", "slip_limit", "largest slip of a cup along the face so far"),
        ObsField("gap", "m", "seal_gap", "largest cup gap from the face"),
        ObsField("sealed", "1", "1", "fraction of the cups still sealed"),
        ObsField("alpha_c", "rad/s^2", "60 rad/s^2", "classical alpha (prism: of the active joint)"),
        ObsField("fv_c", "N", "capacity", "classical F_v"),
    )
    scenario_params = (
        Param("case", str, "box", "Case I box, Case II trapezoid (wrap pose), Case III sphere, "
              "Section 5's prism along A-B-C-D", choices=ENV_CASES),
        Param("mu", float, 0.6, "friction coefficient of every cup contact", gt=0),
        Param("mass", float, None, "object mass (inertia scaled with it); None: the case's, 5 kg "
              "(sphere 10 kg)", unit="kg", gt=0, optional=True),
        Param("cup", str, "30mm", "Festo VASB cup: capacity 34 N (30mm) or 56 N (40mm) at -70 kPa, "
              "the baseline's vacuum and the F_v clip", choices=tuple(CUP_CAPACITY)),
        Param("grasp_location", int, None, "where the gripper holds the prism (cases.prism_grasps); "
              "case='prism' only; None: 3", choices=GRASP_LOCATIONS, optional=True),
        Param("sphere_radius", float, 4 * PHALANX_LENGTH, "radius of the Case III sphere (4L; read by "
              "case='sphere' only); one the fingers cannot close on is refused", unit="m", gt=0),
        Param("theta_f_deg", float, None, "the planar rotation (not the prism: its path is fixed; not "
              "task='benchmark': it draws the target); None: 90", unit="deg", gt=0, optional=True),
        Param("safety_factor", float, 1.0, "the baseline's T* keeps the peak MVF within capacity / "
              "safety_factor", gt=0),
        Param("duration", float, None, "episode length: the carry (T*), then the hold; longer than "
              "T*; None: 1.2 s (prism 4 s)", unit="s", gt=0, optional=True),
        SHARED["control_dt"].replace(default=0.01),
        SHARED["physics_dt"].replace(default=5e-4),
        SHARED["residual_scale"].replace(default=(20.0, 10.0), unit="rad/s^2, N",
                                         meaning="alpha and F_v added per unit of residual action"),
        SHARED["command_scale"].replace(default=(60.0, 60.0), unit="rad/s^2, N",
                                        meaning="alpha and F_v per unit of direct action"),
        Param("goal_weight", float, 1.0, "weight of the goal term of the reward", ge=0),
        SHARED["effort_weight"].replace(default=0.1, meaning="weight of the vacuum term of the reward"),
        Param("loss_penalty", float, 100.0, "reward lost on the step the object is lost", ge=0),
        Param("randomize_mass", float, 0.0, "the object's mass drawn uniformly within +- this fraction "
              "at each reset (hidden from the controller)", ge=0, lt=1),
        Param("randomize_mu", float, 0.0, "mu drawn uniformly within +- this fraction at each reset "
              "(hidden from the controller)", ge=0, lt=1),
        SHARED["sensor_noise_std"].replace(unit="rad (prism reach: m)", meaning="Gaussian noise on the "
                                           "joint positions the controller measures (from the env's "
                                           "np_random), in the observation's theta and e_theta too"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        if kw.case == "prism" and kw.theta_f_deg is not None:
            raise ValueError("theta_f_deg applies to case='box', 'trapezoid' or 'sphere'; "
                             "the prism's path A-B-C-D is fixed (Section 5)")
        if kw.case != "prism" and kw.grasp_location is not None:
            raise ValueError(f"grasp_location applies to case='prism' only (valid: {GRASP_LOCATIONS}); "
                             f"case={kw.case!r} has the paper's one grasp")
        if kw.task == "benchmark" and kw.theta_f_deg is not None:
            raise ValueError(f"theta_f_deg sets the paper task's target; task='benchmark' draws its own "
                             f"({BENCHMARK_THETA_F_DEG} deg): pass one of them")
        if kw.case == "sphere":  # the closure of Figure 2: each phalanx turns until its cup touches
            try:
                sphere_betas(kw.sphere_radius)
            except ValueError:
                raise ValueError(f"sphere_radius={kw.sphere_radius!r} m: the fingers (phalanx L = "
                                 f"{PHALANX_LENGTH} m) cannot close on so small a sphere") from None

    def _scenario_build(self, kw) -> ScenarioSetup:
        self.case, self.cup, self.prism = kw.case, kw.cup, kw.case == "prism"
        self.grasp_location = (3 if kw.grasp_location is None else kw.grasp_location) if self.prism else None
        self.sphere_radius = kw.sphere_radius
        grasp, self.radius = self._nominal_grasp(kw.mass)  # radius: |G - C|, None for the prism
        self.mu_nominal, self.mass_nominal = kw.mu, float(grasp.mass)
        self._inertia_nominal = grasp.inertia
        self.capacity = CUP_CAPACITY[kw.cup]
        self.theta_f = float(np.radians(90.0 if kw.theta_f_deg is None else kw.theta_f_deg))
        self.duration = DEFAULT_DURATION[kw.case] if kw.duration is None else kw.duration
        self.goal_weight, self.loss_penalty = kw.goal_weight, kw.loss_penalty
        self.randomize_mass, self.randomize_mu = kw.randomize_mass, kw.randomize_mu
        self.safety_factor = kw.safety_factor
        # the controller's model of the object (the nominal one); the object really carried may
        # differ (randomize_*, task="benchmark"): its own problem then gives the metrics' MVF
        self.problem = self.object_problem = MVFProblem(grasp, kw.mu)
        self._plans: dict[float, tuple[float, PiecewiseAccelerationLaw]] = {}  # theta_f -> (T*, law)
        self._plan_grid = 3 * kw.control_dt  # the law's jumps on control instants
        try:
            if self.prism:
                # the path's jumps fall anywhere in a control period: the controller holds the
                # law's mean acceleration over each period, so T is searched on the control grid
                def peak(t_move: float) -> float:
                    return float(np.max(warehouse_profile(self.problem, t_move / 30, t_move)[1]))

                self.move_time = shortest_duration(peak, self.capacity / kw.safety_factor, t_min=0.3,
                                                   grid=kw.control_dt)
                self.law = warehouse_path(self.move_time)
            else:
                self.move_time, self.law = self._plan(self.theta_f)
        except ValueError as err:  # the quasi-static MVF alone exceeds the cup
            raise ValueError(f"the cups cannot hold this object at any speed (case={kw.case!r}, mass, "
                             f"mu, sphere_radius, cup={kw.cup!r}, safety_factor={kw.safety_factor}): "
                             f"{err}") from None
        if self.move_time >= self.duration:
            raise ValueError(f"the carry needs {self.move_time:.2f} s >= duration {self.duration} s")
        self.controller = MVFShortestTimeController(self.law, self.capacity,
                                                    period=kw.control_dt if self.prism else None)
        shape = ("box", PRISM_SIZE) if self.prism else case_shape(kw.case, kw.sphere_radius)
        self.sim = VacuumGripperSim(grasp, self.radius, shape, kw.mu, SimParams(physics_dt=kw.physics_dt),
                                    path="warehouse" if self.prism else "planar")
        obj = self.sim.model.body("object").id
        # the object as built, restored by every reset before an episode's mass and mu apply
        self._object_nominal = (obj, self.sim.model.body_mass[obj], self.sim.model.body_inertia[obj].copy(),
                                self.sim.model.geom_friction[:, 0].copy())
        self._theta_f_nominal = self.theta_f
        #: what the controller measured and computed at the latest sample (observed as theta,
        #: e_theta, mvf, margin); ``samples``: (t, e, alpha, F_v, MVF) per control period, the metrics'
        self.measurement = VacuumMeasurement(self.sim.q, np.zeros(self.sim.n_joints), 0.0)
        self.samples: list[tuple[float, float, float, float, float]] = []
        s = self.sim.sim
        return ScenarioSetup(
            model=self.sim.model, data=self.sim.data, n_steps=int(round(self.duration / kw.control_dt)),
            residual_scale=kw.residual_scale, command_scale=kw.command_scale,
            command_limit=(1e3, self.capacity),
            obs_scales={"1": 1.0, "5 rad/s": _OMEGA_SCALE, "capacity": self.capacity,
                        "slip_limit": s.slip_limit, "seal_gap": s.seal_gap, "60 rad/s^2": _ALPHA_SCALE},
        )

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

    # ---- episode hooks ------------------------------------------------------------------
    def _scenario_sample_task(self, rng) -> dict:
        """The conditions of one benchmark episode (docs/vacuum.md, "Benchmark task"): the
        object's mass and friction (hidden: the baseline plans for the nominal object) and, for
        the planar cases, the target angle (known: the baseline replans its T* for it)."""
        c = {"mass": float(self.mass_nominal * rng.uniform(*BENCHMARK_RANGES["mass_factor"])),
             "mu": float(rng.uniform(*BENCHMARK_RANGES["mu"]))}
        if not self.prism:
            c["theta_f_deg"] = float(rng.choice(BENCHMARK_THETA_F_DEG))
        return c

    def _scenario_reset(self, options) -> None:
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
        self.sim.reset()
        self.samples = []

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

    def _joint_targets(self) -> np.ndarray:
        """q_F: every joint's target (the planar cases: theta_f; the prism: D's joint positions)."""
        return np.atleast_1d(self.law.theta_f).astype(float)

    def active_joint(self) -> int:
        """The joint the action's alpha drives now: the prism's leg under way (0 for the planar cases)."""
        return self.law.active_leg(self.time) if self.prism else 0

    def _vacuum(self, command: np.ndarray) -> float:
        """F_v (N) the cups pull with under ``command``: its F_v clipped to [0, capacity]."""
        return float(np.clip(command[1], 0.0, self.capacity))

    def _lost_this_step(self) -> bool:
        """Whether the object was lost during the latest control period (its ``lost_time`` falls
        after the period's start; half a physics step of margin for the rounding of t)."""
        return self.sim.lost and self.sim.lost_time > self.time - self.control_dt + 0.5 * self.physics_dt

    def _error(self) -> float:
        """Distance to the goal: theta_f - theta (rad) for the planar cases; for the prism the
        mean over the three joints of |1 - q_k / q_F,k| (0 at D, 1 at A)."""
        if self.prism:
            return float(np.mean(np.abs(1.0 - self.sim.q / self._joint_targets())))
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
        q = self._measure()
        alpha, fv = self.controller.command(self.time, q if self.prism else float(q[0]),
                                            self.sim.qd if self.prism else self.sim.omega)
        alpha = np.atleast_1d(alpha).astype(float)
        self.measurement = VacuumMeasurement(q, alpha, self._mvf(alpha))
        return np.array([alpha[self.active_joint()], fv])

    def _advance_physics(self, u: np.ndarray, t0: float) -> None:
        fv = self._vacuum(u)
        alpha = self.measurement.alpha.copy()
        alpha[self.active_joint()] = u[0]  # the action drives the leg under way; the others keep the plan/PD
        cmd = alpha if self.prism else float(alpha[0])
        e0, mvf_start = self._error(), self._mvf(alpha, self.object_problem)
        self.sim.advance(cmd, fv, t0, self.n_substeps)  # the period's physics steps, t0 + i physics_dt
        # the MVF (of the object really carried) grows with theta and omega within the period: its
        # end (the left limit of the next jump) is where the peaks sit, so keep the larger end
        self.samples.append((t0, e0, float(u[0]), fv, max(mvf_start, self._mvf(alpha, self.object_problem))))

    def _scenario_obs_values(self) -> dict[str, float]:
        gap, _ = self.sim.cup_offsets()
        m, cap = self.measurement, self.capacity
        if self.prism:
            q_f = self._joint_targets()
            progress = float(np.mean(m.q / q_f))
            speed = float(self.sim.qd[self.active_joint()])
            error = float(np.mean(np.abs(1.0 - m.q / q_f)))
        else:
            progress, speed = float(m.q[0]) / self.theta_f, self.sim.omega
            error = (self.theta_f - float(m.q[0])) / self.theta_f
        values = {"theta": progress, "omega": speed, "e_theta": error, "phase": self.time / self.duration,
                  "fv": self._vacuum(self.applied_command), "mvf": m.mvf, "margin": cap - m.mvf,
                  "slip": self.sim.slip, "gap": float(gap.max()), "sealed": float(self.sim.sealed.mean()),
                  "alpha_c": self.classical_command[0], "fv_c": self.classical_command[1]}
        return {k: 0.0 if np.isnan(v) else v for k, v in values.items()}  # an infeasible MVF is NaN

    def _scenario_record(self, command: np.ndarray, t: float) -> None:  # recorded in _advance_physics
        pass

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        dt = self.control_dt
        return {
            "goal": -self.goal_weight * abs(self._error()) / self._error_scale() * dt,
            "vacuum": -self.effort_weight * (self._vacuum(command) / self.capacity) ** 2 * dt,
            "loss": -self.loss_penalty if self._lost_this_step() else 0.0,
        }

    def _scenario_terminated(self) -> bool:
        return self.sim.lost

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``dropped``: the object is lost on this step (slipped ``slip_limit``, 10 mm, along the
        face, or every seal gone; the episode then ends); ``seal_lost``: some cup has lost its
        seal (more than ``seal_gap``, 5 mm, off the face: model.SimParams), counted every step
        after. The paper's constraint is that every cup holds: eqs. 11-13 with F_v >= MVF."""
        return {"dropped": float(self._lost_this_step()), "seal_lost": float(not self.sim.sealed.all())}

    def _scenario_info(self) -> dict:
        return {"lost": self.sim.lost, "slip": self.sim.slip, "mvf": self.measurement.mvf}

    def _scenario_metrics(self) -> dict:
        r = np.array(self.samples) if self.samples else np.zeros((0, 5))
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
