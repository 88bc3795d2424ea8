"""CableFailureRecovery-v0: the planar cable robot loses cable 1 and must stop without crashing."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from scipy.optimize import fsolve

from fo_envs.controllers.augmented_pd import AugmentedPD
from fo_envs.controllers.cable_statics import GRAVITY, statically_feasible, structure_matrix
from fo_envs.controllers.nmpc import EmergencyNmpc, NmpcSettings
from fo_envs.core.contract import ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics, settling_time
from fo_envs.envs.cdpr.gains import APD_GAINS
from fo_envs.envs.cdpr.model import FRAME, CableRobot, CdprParams, SimParams
from fo_envs.envs.cdpr.workspace import static_workspace

CONTROLLERS = ("nmpc", "apd")
_CABLES = (1, 2, 3, 4)
#: the per-cable observation names, in cable order
_OBS_F, _OBS_DTHETA, _OBS_FC, _OBS_BROKEN = (tuple(f"{k}_{i}" for i in _CABLES)
                                             for k in ("f", "dtheta", "fc", "broken"))
#: the platform is "at rest" once its speed stays below this (m/s)
REST_SPEED = 0.01

# ``task="benchmark"``: the conditions of a deployed robot (docs/cdpr.md, "Benchmark task")
#: start pose box (m): x, y; drawn uniformly inside it and inside the pre-failure SEW's core
BENCHMARK_START_BOX = ((-0.35, 0.35), (0.45, 0.75))
#: the start pose keeps this many grid cells (1 cm each) of pre-failure SEW around it
BENCHMARK_START_MARGIN_CELLS = 3
#: break time (s), uniform: the failure comes at any moment of the hold
BENCHMARK_BREAK_TIME = (0.05, 0.5)
#: true platform mass with its payload (kg), uniform; the controllers keep their model's m_p = 1 kg
BENCHMARK_MASS = (0.8, 1.5)


def hold_equilibrium(robot: CableRobot, apd: AugmentedPD, r_des,
                     mass: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r, theta, f_D): the closed-loop rest state of the platform held by the APD at ``r_des``.

    The cables stretch under load, so the APD (which measures only drum angles) holds the
    platform a fraction of a millimetre from ``r_des``; solve platform statics (2 equations)
    and drum statics f_i = f_D,i (4) for r and theta. ``mass``: the platform's true mass (kg;
    default the model's m_p), which may differ from the APD's model of it (a payload)."""
    p = robot.params
    mass = p.mass if mass is None else float(mass)
    r_des = np.asarray(r_des, dtype=float)
    m = robot.m
    zero = np.zeros(m)

    def command(r, theta):
        l_meas = robot.l_free0 + theta * p.r_drum
        at, pinv = apd._structure(r_des if apd.structure_at == "desired" else r)
        w = apd.wrench(at, l_meas, zero, robot.l_free0, zero, (0.0, 0.0))
        fm = np.full(m, 0.5 * (p.f_min + p.f_max))
        return fm + pinv @ (w - at @ fm)

    def residual(z):
        r, theta = z[:2], z[2:]
        f, v, _ = robot.cable_state(r, np.zeros(2), theta, zero)
        return np.concatenate([(v @ f + mass * GRAVITY) / p.f_max, (f - command(r, theta)) / p.f_max])

    theta0 = robot.static_state(r_des, command(r_des, zero))
    z, _, ok, msg = fsolve(residual, np.concatenate([r_des, theta0]), xtol=1e-12, full_output=True)
    if ok != 1 or np.abs(residual(z)).max() > 1e-8:
        raise ValueError(f"the APD cannot hold the platform at {tuple(r_des)} m ({msg})")
    r, theta = z[:2], z[2:]
    f_d = command(r, theta)
    if np.any(f_d < p.f_min - 1e-9) or np.any(f_d > p.f_max + 1e-9):
        raise ValueError(f"start pose {tuple(r_des)} m is outside the pre-failure workspace: the "
                         f"force distribution {np.round(f_d, 2).tolist()} N leaves [{p.f_min}, {p.f_max}] N")
    return r, theta, f_d


class CableFailureRecoveryEnv(ControlledEnv):
    """Planar 4-cable robot (Boumann & Bruckmann 2022): a cable breaks, stop the platform safely.

    ## Description

    The default episode is the paper's case (Sections 5.2-5.4): the platform (1 kg) is held
    by the augmented PD at r_p = [-0.35, 0.65] m, cable 1 (top left) breaks at 0.25 s and
    the episode lasts 4 s at the 2 kHz control rate (physics at 16 kHz). ``controller``:

    - ``"nmpc"`` (default): the APD until the failure, then the emergency NMPC (eqs. 12-18)
      over the three remaining cables, with ideal failure detection and pose measurement;
    - ``"apd"``: the APD throughout, with no emergency strategy (it crashes, Section 5.2).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``: the commanded cable forces f_D,i (N), i = 1..4; the drives
    get tau_D = f_D r_d.

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0-3 | f_D,1..4 (N) | ``residual_scale a_i`` (20 N) | ``command_scale a_i`` (150 N) |

    The command is then clipped to [0, f_max]; after the failure, in ``"nmpc"`` mode the
    broken cable's drive gets no torque (the emergency controller knows of the failure).

    ## Observation Space

    ``Box(-inf, inf, (24,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    ``measured_position`` is the pose (m) the controllers measured at the latest sample (with
    ``sensor_noise_std``): the observation's x, y and the SEW test use it.

    ## Rewards

    Per control step dt = 0.5 ms: ``motion = -(|v| / 1 m/s)^2 dt`` after the failure (bring the
    platform to rest quickly), ``outside = -outside_penalty dt`` while r_p is outside the
    post-failure workspace, ``slack = -slack_penalty (share of intact cables slack) dt``,
    ``force_peak = -force_penalty sum_i max(0, peak f_i / f_max - 1) dt`` (peaks over the physics
    steps), ``effort = -effort_weight sum_i (u_i / f_max)^2 dt`` and ``crash = -crash_penalty``
    once. They sum to the reward (``info["reward_terms"]``).

    ## Starting State

    ``task="paper"`` (default): the platform at rest at ``start``, held by the APD (in its
    closed-loop equilibrium), cable ``broken_cable`` breaking at ``break_time`` (or drawn by
    ``start_range``, ``break_time_range``, ``broken_cable="random"``). ``task="benchmark"`` draws
    at ``reset(seed=...)`` (``info["conditions"]``; docs/cdpr.md): the start pose uniform in
    x in [-0.35, 0.35] m, y in [0.45, 0.75] m inside the pre-failure SEW (3 cm from its border),
    the broken cable uniform in 1-4, the break time uniform in [0.05, 0.5] s and the platform's
    true mass (with its payload) uniform in [0.8, 1.5] kg; the controllers keep their model's
    1 kg. None of it is observed (the broken cable only once it has broken). The episode's
    conditions are ``r_des`` (the held pose), ``cable`` (0-based), ``t_break`` and ``plant_mass``.
    ``reset`` takes no options. A start the APD cannot hold raises ``ValueError`` at reset.

    ## Episode End

    Terminated on a crash (the platform touches the frame: ground, walls or top) or a
    divergence; truncated after ``duration`` (4 s, 8000 steps).

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    Per step, each 0 or 1: ``crash``, ``slack`` (an intact cable at zero force), ``force_limit``
    (a measured cable force above f_max = 150 N).

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction, and so do a ``duration`` shorter than one control
    period, a ``break_time_range`` not within [0, duration), ``nmpc_blocks > nmpc_horizon``,
    ``nmpc_solver="slsqp"`` with ``nmpc_horizon > 1`` and a ``start`` (with ``start_range``)
    not inside the frame):

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version; task, action_delay, sensor_noise_std and info['cost'] added; the
      default (paper) episode is unchanged.
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (types, NaN, inf, bounds, lengths; a ``start_range`` box that leaves the frame);
      ``reset`` refuses options. Every episode is bit-identical (tests/envs/test_cdpr_contract.py).
    """

    controllers = CONTROLLERS
    default_controller = "nmpc"
    batched = "fo_envs.envs.cdpr.batched:CableFailureRecoveryBatch"
    command_names = ("f_D1", "f_D2", "f_D3", "f_D4")
    obs_fields = (
        ObsField("x", "m", "0.5 m", "platform position r_p minus the start pose, as measured"),
        ObsField("y", "m", "0.5 m", "platform position r_p minus the start pose, as measured"),
        ObsField("vx", "m/s", "1 m/s", "platform velocity"),
        ObsField("vy", "m/s", "1 m/s", "platform velocity"),
        *(ObsField(f"f_{i}", "N", "f_max", f"measured force of cable {i} (last physics step)")
          for i in _CABLES),
        *(ObsField(f"dtheta_{i}", "rad/s", "50 rad/s", f"drum {i} velocity (> 0 unwinds)") for i in _CABLES),
        *(ObsField(f"fc_{i}", "N", "f_max", f"the classical command f_D,{i}") for i in _CABLES),
        *(ObsField(f"broken_{i}", "1", "1", f"1 once cable {i} has broken (ideal failure detection)")
          for i in _CABLES),
        ObsField("in_sew", "1", "1", "1 if the measured r_p is in the current static equilibrium workspace"),
        ObsField("since_break", "s", "1 s", "time since the failure (0 before)"),
        ObsField("speed", "m/s", "1 m/s", "platform speed"),
        ObsField("phase", "1", "1", "t / duration"),
    )
    scenario_params = (
        Param("start", float, (-0.35, 0.65), "r_D, the pose the APD holds before the failure (paper task)",
              unit="m", shape=2),
        Param("start_range", float, 0.0, "half-width of the box around ``start`` the start is drawn "
              "from, uniformly, at each reset (paper task); 0: ``start``", unit="m", ge=0),
        Param("break_time", float, 0.25, "when the cable breaks (paper task; past ``duration``: never)",
              unit="s", ge=0),
        Param("break_time_range", float, None, "(lo, hi): the break time drawn uniformly at each reset "
              "(paper task), 0 <= lo <= hi < duration; None: ``break_time``", unit="s", shape=2, ge=0,
              optional=True),
        Param("broken_cable", (int, str), 1, "the cable that breaks (paper task), 1 is top left; "
              "`random`: drawn at each reset", choices=(1, 2, 3, 4, "random")),
        Param("duration", float, 4.0, "episode length", unit="s", gt=0),
        Param("nmpc_horizon", int, 1, "n_p, the NMPC's prediction horizon (the paper's: 1)",
              unit="control steps", ge=1),
        Param("nmpc_blocks", int, 1, "n_c, the force moves over the horizon, <= nmpc_horizon", ge=1),
        Param("nmpc_w_static", float, 0.0, "terminal static-equilibrium weight (nmpc_horizon > 1 only)",
              unit="1/N^2", ge=0),
        Param("nmpc_w_target", float, 0.0, "terminal weight on the distance to the nearest pose in the "
              "post-failure SEW (nmpc_horizon > 1 only)", unit="1/m^2", ge=0),
        Param("nmpc_solver", str, "daqp", "`daqp`: the exact QP; `slsqp`: SciPy's SLSQP, the fmincon "
              "stand-in (nmpc_horizon 1 only)", choices=("daqp", "slsqp")),
        Param("nmpc_max_iter", int, 1000, "SLSQP's iteration limit (Section 5.5 limits fmincon to 10)",
              ge=1),
        Param("apd_structure_at", str, "desired", "the pose the APD's structure matrix A^T is evaluated at: "
              "`desired` (the paper's: the APD measures no pose) or the true pose",
              choices=("desired", "measured")),
        Param("apd_on_infeasible", str, "zero", "the APD when its force distribution fails: `zero` "
              "torque from then on (the paper's), or `clip` to [f_min, f_max]", choices=("zero", "clip")),
        Param("drum_viscous_friction", float, 0.05, "mu_c, the drums' viscous friction",
              unit="N m s/rad", ge=0),
        Param("damper_may_push", bool, False, "f = k dl + d dl' whenever the cable is stretched, so the "
              "damper can push (a sensitivity option); False: eq. 6, a cable never pushes"),
        SHARED["control_dt"].replace(default=5e-4, meaning="dt_c, the controllers' sampling period, "
                                     "one env step"),
        SHARED["physics_dt"].replace(default=1.0 / 16000.0),
        SHARED["residual_scale"].replace(default=20.0, unit="N",
                                         meaning="cable force added per unit of residual action"),
        SHARED["command_scale"].replace(default=150.0, unit="N",
                                        meaning="cable force per unit of direct action"),
        SHARED["effort_weight"].replace(default=0.01),
        Param("outside_penalty", float, 1.0, "penalty per second outside the post-failure SEW, "
              "after the failure", unit="1/s", ge=0),
        Param("slack_penalty", float, 1.0, "weight of the slack term: the share of intact cables slack "
              "over the step, per second", unit="1/s", ge=0),
        Param("force_penalty", float, 100.0, "weight of the force_peak term: sum_i max(0, peak f_i / "
              "f_max - 1), per second", unit="1/s", ge=0),
        Param("crash_penalty", float, 10.0, "penalty on the crash (once)", ge=0),
        SHARED["sensor_noise_std"].replace(unit="m", meaning="Gaussian noise on what the controllers "
                                           "measure: the APD's cable lengths, the NMPC's pose (and the "
                                           "observed x, y)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        if round(kw.duration / kw.control_dt) < 1:
            raise ValueError(f"duration ({kw.duration} s) must last at least one control period "
                             f"(control_dt = {kw.control_dt} s)")
        if kw.break_time_range is not None:
            lo, hi = kw.break_time_range
            if not lo <= hi < kw.duration:
                raise ValueError(f"break_time_range must satisfy 0 <= lo <= hi < duration "
                                 f"({kw.duration} s), got {kw.break_time_range!r}")
        if kw.nmpc_blocks > kw.nmpc_horizon:
            raise ValueError(f"nmpc_blocks ({kw.nmpc_blocks}) must be <= nmpc_horizon ({kw.nmpc_horizon})")
        if kw.nmpc_solver == "slsqp" and kw.nmpc_horizon != 1:
            raise ValueError(f"nmpc_solver='slsqp' solves only the paper's nmpc_horizon=1 problem, "
                             f"got nmpc_horizon={kw.nmpc_horizon}; use nmpc_solver='daqp'")
        x0, x1, y0, y1 = FRAME
        (x, y), h = kw.start, kw.start_range
        if not (x0 < x - h and x + h < x1 and y0 < y - h and y + h < y1):
            raise ValueError(f"start {kw.start!r} m (+- start_range {h} m) must lie inside the frame "
                             f"x in ({x0}, {x1}), y in ({y0}, {y1})")

    def _scenario_build(self, kw) -> ScenarioSetup:
        p = CdprParams(mu_viscous=kw.drum_viscous_friction, damper_may_push=kw.damper_may_push)
        self.robot = CableRobot(p, SimParams(physics_dt=kw.physics_dt), start=kw.start)
        self.nominal_start = np.asarray(kw.start, dtype=float)
        self.start_range = kw.start_range
        self.break_time, self.break_time_range = kw.break_time, kw.break_time_range
        self.broken_cable_choice = kw.broken_cable
        self.duration = kw.duration
        self.apd = AugmentedPD(p.anchor_matrix, p.mass, p.f_min, p.f_max, APD_GAINS,
                               structure_at=kw.apd_structure_at, on_infeasible=kw.apd_on_infeasible)
        self._apd_hold = AugmentedPD(p.anchor_matrix, p.mass, p.f_min, p.f_max, APD_GAINS,
                                     structure_at=kw.apd_structure_at, on_infeasible="clip")
        self.nmpc = EmergencyNmpc(p.anchor_matrix, p.mass, NmpcSettings(
            dt=kw.control_dt, f_min=p.f_min, f_max=p.f_max, horizon=kw.nmpc_horizon,
            n_blocks=kw.nmpc_blocks, w_static=kw.nmpc_w_static, w_target=kw.nmpc_w_target,
            solver=kw.nmpc_solver, max_iter=kw.nmpc_max_iter))
        self.outside_penalty, self.slack_penalty = kw.outside_penalty, kw.slack_penalty
        self.force_penalty, self.crash_penalty = kw.force_penalty, kw.crash_penalty
        self._platform_body = self.robot.model.body("platform").id
        self.plant_mass = p.mass
        self.workspace_pre = static_workspace(p)
        #: the platform pose (m) the controllers measured at the latest sample (with the sensor
        #: noise): the NMPC's input, observed as x, y, and what the SEW test reads
        self.measured_position = self.nominal_start.copy()
        #: f_D (N) at the start's hold (the APD's closed-loop equilibrium): the drives' torque at
        #: t = 0, and the NMPC's warm start if the cable breaks at t = 0
        self.hold_forces = np.zeros(4)
        self._hold_cache: dict = {}
        self._reset_buffers()
        return ScenarioSetup(
            model=self.robot.model, data=self.robot.data, n_steps=int(round(kw.duration / kw.control_dt)),
            residual_scale=kw.residual_scale, command_scale=kw.command_scale, command_limit=None,
            obs_scales={"0.5 m": 0.5, "1 m/s": 1.0, "f_max": p.f_max, "50 rad/s": 50.0, "1 s": 1.0, "1": 1.0},
        )

    def _reset_buffers(self) -> None:
        self.metrics = EpisodeMetrics(self.keywords.control_dt, ("vx", "vy"), self.command_names)
        self._log: list[np.ndarray] = []  # episode_log()'s rows: t, r, v, peak f, slack, theta', theta, f
        #: the NMPC's wall-clock time per cycle (ns, ``perf_counter_ns``), this episode
        self.solve_times_ns: list[int] = []
        #: over the latest control step, per cable: the peak measured force (N) and the number of
        #: physics steps at zero force (``CableRobot.advance``); the reward and the cost read them
        self.peak_forces = np.zeros(4)
        self.slack_steps = np.zeros(4)
        self.crash_time = float("nan")

    @property
    def failed(self) -> bool:
        """Whether a cable has broken in this episode (the cable model's state)."""
        return self.robot.any_broken

    # ---- episode setup -----------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        """The benchmark's conditions (docs/cdpr.md): a start pose in the core of the pre-failure
        SEW, any of the four cables, a break time during the hold, the platform's true mass."""
        from scipy.ndimage import binary_erosion

        ws = self.workspace_pre
        core = binary_erosion(ws.inside, iterations=BENCHMARK_START_MARGIN_CELLS)
        (x_lo, x_hi), (y_lo, y_hi) = BENCHMARK_START_BOX
        while True:  # rejection: uniform over the box's part of the SEW core (most of the box)
            x, y = float(rng.uniform(x_lo, x_hi)), float(rng.uniform(y_lo, y_hi))
            i = int(round((x - ws.xs[0]) / (ws.xs[1] - ws.xs[0])))
            j = int(round((y - ws.ys[0]) / (ws.ys[1] - ws.ys[0])))
            if core[j, i]:
                break
        return {"start_x": x, "start_y": y, "broken_cable": int(rng.integers(1, 5)),
                "break_time": float(rng.uniform(*BENCHMARK_BREAK_TIME)),
                "platform_mass": float(rng.uniform(*BENCHMARK_MASS))}

    def _scenario_reset(self, options: dict) -> None:
        rng = self.np_random
        c = self.task_conditions
        if c:  # task="benchmark": the drawn conditions replace the keywords' case
            start = np.array([c["start_x"], c["start_y"]])
            self.t_break, self.cable = c["break_time"], c["broken_cable"] - 1
            self.plant_mass = c["platform_mass"]
        else:
            start = self.nominal_start.copy()
            if self.start_range > 0:
                start = start + rng.uniform(-self.start_range, self.start_range, 2)
            self.t_break = (float(rng.uniform(*self.break_time_range)) if self.break_time_range is not None
                            else self.break_time)
            self.cable = (int(rng.integers(0, 4)) if self.broken_cable_choice == "random"
                          else int(self.broken_cable_choice) - 1)
            self.plant_mass = self.robot.params.mass
        # the plant's mass (a payload) is set on every reset, so the paper task gets m_p back
        self.mj_model.body_mass[self._platform_body] = self.plant_mass
        self.workspace_post = static_workspace(self.robot.params, broken=(self.cable,))
        self.r_des = start
        self.robot.repair()  # the last episode's broken cable must not enter the new equilibrium
        self.robot.set_start(start)
        key = (float(start[0]), float(start[1]), float(self.plant_mass))
        if c:  # a fresh start every episode: no cache to grow
            r0, theta0, f0 = hold_equilibrium(self.robot, self._apd_hold, start, self.plant_mass)
        else:
            if key not in self._hold_cache:
                self._hold_cache[key] = hold_equilibrium(self.robot, self._apd_hold, start)
            r0, theta0, f0 = self._hold_cache[key]
        self.robot.set_state(r0, theta=theta0, torque=f0 * self.robot.params.r_drum)
        self.apd.reset()
        self.nmpc.reset()
        self._reset_buffers()
        self.hold_forces = f0.copy()

    # ---- control ------------------------------------------------------------------
    def _scenario_classical_command(self) -> np.ndarray:
        t = self.time
        rob = self.robot
        if not self.failed and t >= self.t_break - 1e-12:
            rob.break_cable(self.cable)  # the cable model's output becomes zero (Section 5.2)
            if self.controller_name == "nmpc":
                keep = [i for i in range(4) if i != self.cable]
                target = (self.workspace_post.nearest_inside(rob.position())
                          if self.nmpc.settings.horizon > 1 else None)
                # warm start: the APD's last command (the hold's if the cable breaks at t = 0)
                last = self.classical_command if t > 0 else self.hold_forces
                self.nmpc.start(keep, last[keep], target=target)
        r_meas = rob.data.qpos[0:2].copy()  # the pose measurement (Section 5.3: ideal by default)
        if self.sensor_noise_std > 0:
            r_meas += self.np_random.normal(0.0, self.sensor_noise_std, 2)
        self.measured_position = r_meas
        if self.failed and self.controller_name == "nmpc":
            t0 = time.perf_counter_ns()
            fs = self.nmpc.command(r_meas, rob.data.qvel[0:2])
            self.solve_times_ns.append(time.perf_counter_ns() - t0)
            f = np.zeros(4)
            f[self.nmpc.active] = fs
        else:
            l_meas, ld_meas = rob.measured_lengths()
            if self.sensor_noise_std > 0:  # the drum encoders' lengths (Section 4.2)
                l_meas = l_meas + self.np_random.normal(0.0, self.sensor_noise_std, 4)
            zero = np.zeros(4)
            f = self.apd.command(l_meas, ld_meas, self.r_des, rob.l_free0, zero, r_meas=r_meas, t=t)
        return f

    def _actuator_command(self, command: np.ndarray) -> np.ndarray:
        """Cable forces clipped to [0, f_max] (N); the broken drive idles under the NMPC."""
        f = np.clip(command, 0.0, self.robot.params.f_max)
        if self.controller_name == "nmpc" and self.robot.any_broken:
            f[self.robot.broken] = 0.0
        return f

    def _advance_physics(self, u: np.ndarray, t0: float) -> None:
        self._scenario_record(u, t0)
        self.peak_forces, self.slack_steps, crashed = self.robot.advance(u * self.robot.params.r_drum,
                                                                         self.n_substeps)
        if crashed and not np.isfinite(self.crash_time):
            self.crash_time = t0 + self.control_dt
        q, v = self.mj_data.qpos.tolist(), self.mj_data.qvel.tolist()  # plain floats: a cheap row
        self._log.append([t0 + self.control_dt, *q[0:2], *v[0:2], *self.peak_forces.tolist(),
                          *self.slack_steps.tolist(), *v[2:6], *q[2:6], *self.robot.forces.tolist()])

    # ---- task ---------------------------------------------------------------------
    def in_sew(self) -> bool:
        """Whether the measured pose is in the current SEW (the pre-failure one, then the post-failure)."""
        ws = self.workspace_post if self.failed else self.workspace_pre
        return ws.contains(self.measured_position)

    def _scenario_obs_values(self) -> dict[str, float]:
        rob = self.robot
        vx, vy, *dtheta = rob.data.qvel.tolist()
        x, y = (self.measured_position - self.nominal_start).tolist()
        out = {"x": x, "y": y, "vx": vx, "vy": vy, "in_sew": float(self.in_sew()),
               "since_break": max(0.0, self.time - self.t_break) if self.failed else 0.0,
               "speed": float(np.hypot(vx, vy)), "phase": self.time / self.duration}
        out.update(zip(_OBS_F, rob.forces.tolist(), strict=True))
        out.update(zip(_OBS_DTHETA, dtheta, strict=True))
        out.update(zip(_OBS_FC, self.classical_command.tolist(), strict=True))
        out.update(zip(_OBS_BROKEN, map(float, rob.broken.tolist()), strict=True))
        return out

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, self.robot.data.qvel[0:2], command)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        # plain floats on the 4 cables (NumPy's per-call cost on 4-vectors is most of this hook's);
        # the same operations in the same order as NumPy's (its sum of 4 is sequential), bit for bit
        dt = self.control_dt
        rob = self.robot
        failed = rob.any_broken
        f_max = rob.params.f_max
        intact = [not b for b in rob.broken.tolist()]
        slack = sum(s for s, ok in zip(self.slack_steps.tolist(), intact, strict=True) if ok)
        peak = sum(max(p / f_max - 1.0, 0.0) for p in self.peak_forces.tolist())
        effort = sum(c * c for c in (c / f_max for c in command.tolist()))
        v = rob.data.qvel[0:2]
        return {
            "motion": -float(v @ v) * dt if failed else 0.0,
            "outside": -self.outside_penalty * dt if (failed and not self.in_sew()) else 0.0,
            "slack": -self.slack_penalty * slack / (self.n_substeps * sum(intact)) * dt,
            "force_peak": -self.force_penalty * peak * dt,
            "effort": -self.effort_weight * effort * dt,
            "crash": -self.crash_penalty if rob.crashed else 0.0,
        }

    def _scenario_terminated(self) -> bool:
        return bool(self.robot.crashed)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """Per step, 1 if violated: ``crash`` (the platform touched the frame), ``slack`` (an intact
        cable at zero force on some physics step: the paper keeps f >= f_min > 0 in operation,
        Section 2.2), ``force_limit`` (a measured cable force above f_max = 150 N, parameter set (20):
        "should not be surpassed"). The paper's own NMPC episode violates the last two (Section 5.4:
        cables 3 and 4 go slack, impulses 20 N and 50 N over f_max)."""
        rob = self.robot
        f_max = rob.params.f_max
        slack = zip(self.slack_steps.tolist(), rob.broken.tolist(), strict=True)
        return {"crash": float(rob.crashed),
                "slack": float(any(s > 0 and not broken for s, broken in slack)),
                "force_limit": float(any(p > f_max for p in self.peak_forces.tolist()))}

    def _scenario_info(self) -> dict:
        return {"crash": bool(self.robot.crashed), "failed": self.failed,
                "cable_forces": self.robot.forces.copy(), "apd_faulted": self.apd.faulted}

    def episode_log(self) -> dict:
        """The episode so far as arrays, one row per control step (at its end): t, r, v, peak
        cable forces over the step, slack steps, drum rates and angles, cable forces; and the
        commands (``t_command``, ``command``, at each step's start)."""
        g = np.array(self._log) if self._log else np.zeros((0, 25))
        t_cmd, _, u = self.metrics.arrays()
        return {"t": g[:, 0], "r": g[:, 1:3], "v": g[:, 3:5], "f_peak": g[:, 5:9], "slack": g[:, 9:13],
                "dtheta": g[:, 13:17], "theta": g[:, 17:21], "f": g[:, 21:25], "t_command": t_cmd,
                "command": u}

    def _scenario_metrics(self) -> dict:
        p = self.robot.params
        out = self.metrics.summary()
        lg = self.episode_log()
        t, r, v = lg["t"], lg["r"], lg["v"]
        speed = np.hypot(v[:, 0], v[:, 1])
        post = t > self.t_break
        ts = settling_time(t, speed, self.t_break, REST_SPEED) if post.any() else float("nan")
        out["settling_time"] = ts
        out["time_to_stop"] = ts
        out["crash"] = float(self.robot.crashed)
        out["crash_time"] = self.crash_time - self.t_break if np.isfinite(self.crash_time) else float("nan")
        out["break_time"] = self.t_break
        out["broken_cable"] = self.cable + 1
        for i in range(4):
            out[f"f_peak_{i + 1}"] = float(lg["f_peak"][post, i].max()) if post.any() else 0.0
            out[f"slack_time_{i + 1}"] = float(lg["slack"][:, i].sum() * self.physics_dt)
        out["f_peak_over_fmax"] = max(0.0, max(out[f"f_peak_{i + 1}"] for i in range(4)) - p.f_max)
        for k, name in ((0, "vx"), (1, "vy")):
            out[f"{name}_max"] = float(v[post, k].max()) if post.any() else 0.0
            out[f"{name}_min"] = float(v[post, k].min()) if post.any() else 0.0
        out["speed_max"] = float(speed.max()) if speed.size else 0.0
        out["dtheta_max"] = float(np.abs(lg["dtheta"]).max()) if t.size else 0.0
        out["path_length"] = float(np.linalg.norm(np.diff(r, axis=0), axis=1).sum()) if t.size > 1 else 0.0
        end = r[-1] if t.size else self.robot.position()
        out["final_x"], out["final_y"] = float(end[0]), float(end[1])
        ws = self.workspace_post if self.failed else self.workspace_pre
        out["final_in_sew"] = float(ws.contains(end))  # the paper's closed-form SEW (conservative)
        keep = [i for i in range(4) if not self.robot.broken[i]]
        at = structure_matrix(p.anchor_matrix[:, keep], end)
        out["final_statically_feasible"] = float(  # the exact test: some forces in the box hold it
            statically_feasible(at, -self.plant_mass * GRAVITY, p.f_min, p.f_max))
        out["apd_fault_time"] = self.apd.fault_time
        ns = np.array(self.solve_times_ns, dtype=float) * 1e-3
        out["solve_time_mean_us"] = float(ns.mean()) if ns.size else float("nan")
        out["solve_time_p99_us"] = float(np.percentile(ns, 99)) if ns.size else float("nan")
        out["solve_time_max_us"] = float(ns.max()) if ns.size else float("nan")
        return out

    def _render_camera(self):
        return "front"

    def _render_scene_extras(self, scene) -> None:
        """The cables (their forces are computed in Python, so the model has no geoms for them):
        a straight line from each anchor to the platform, grey while slack, then from orange to
        dark red as the force rises to f_max; a broken cable is a short red stub at its anchor."""
        rob = self.robot
        platform = self.mj_data.xpos[self.mj_model.body("platform").id]
        for i in range(rob.m):
            anchor = np.array([rob.anchors[0, i], rob.anchors[1, i], 0.0])
            if rob.broken[i]:
                end = anchor + 0.1 * (platform - anchor) / np.linalg.norm(platform - anchor)
                rgba = (0.9, 0.1, 0.1, 1)
            else:
                load = min(float(rob.forces[i]) / rob.params.f_max, 1.0)
                end = platform
                rgba = (0.55, 0.55, 0.55, 1) if load <= 0 else (0.95 - 0.4 * load, 0.55 * (1 - load), 0.1, 1)
            self._scene_add(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, rgba, start=anchor, end=end, width=0.004)
