"""CableFailureRecovery-v0: the planar cable robot loses cable 1 and must stop without crashing."""

from __future__ import annotations

import time

import mujoco
import numpy as np
from gymnasium.utils import EzPickle
from scipy.optimize import fsolve

from fo_envs.controllers.cdpr import GRAVITY, ApdGains, AugmentedPD, statically_feasible, structure_matrix
from fo_envs.controllers.nmpc import EmergencyNmpc, NmpcSettings
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics, settling_time
from fo_envs.core.validation import check_choice, check_time_steps
from fo_envs.envs.cdpr.model import CableRobot, CdprParams, SimParams
from fo_envs.envs.cdpr.workspace import static_workspace

CONTROLLERS = ("nmpc", "apd")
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


class CableFailureRecoveryEnv(ControlledEnv, EzPickle):
    """Planar 4-cable robot (Boumann & Bruckmann 2022): a cable breaks, stop the platform safely.

    The default episode is the paper's case (Sections 5.2-5.4): the platform (1 kg) is held
    by the augmented PD at r_p = [-0.35, 0.65] m, cable 1 (top left) breaks at 0.25 s and
    the episode lasts 4 s at the 2 kHz control rate (physics at 16 kHz). ``controller``:

    - ``"nmpc"`` (default): the APD until the failure, then the emergency NMPC (eqs. 12-18)
      over the three remaining cables, with ideal failure detection and pose measurement;
    - ``"apd"``: the APD throughout, with no emergency strategy (it crashes, Section 5.2).

    ## Starting State

    ``task="paper"`` (default): the platform at rest at ``start``, held by the APD (in its
    closed-loop equilibrium), cable ``broken_cable`` breaking at ``break_time`` (or drawn by
    ``start_range``, ``break_time_range``, ``broken_cable="random"``). ``task="benchmark"`` draws
    at ``reset(seed=...)`` (``info["conditions"]``; docs/cdpr.md): the start pose uniform in
    x in [-0.35, 0.35] m, y in [0.45, 0.75] m inside the pre-failure SEW (3 cm from its border),
    the broken cable uniform in 1-4, the break time uniform in [0.05, 0.5] s and the platform's
    true mass (with its payload) uniform in [0.8, 1.5] kg; the controllers keep their model's
    1 kg. None of it is observed (the broken cable only once it has broken).

    ## Episode End

    Terminated on a crash (the platform touches the frame: ground, walls or top) or a
    divergence; truncated after ``duration`` (4 s, 8000 steps).

    ## Arguments (beyond the paper's and the reward's keywords, docs/cdpr.md)

    ``task`` ("paper", "benchmark"), ``action_delay`` (control periods, 0), ``sensor_noise_std``
    (m, 0: Gaussian noise on what the controllers measure: the APD's cable lengths from the drum
    angles and the NMPC's platform pose, also the observation's x, y).

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    Per step, each 0 or 1: ``crash``, ``slack`` (an intact cable at zero force), ``force_limit``
    (a measured cable force above f_max = 150 N).

    ## Action space (Box(-1, 1, (4,)))

    The commanded cable forces f_D,i (N), i = 1..4; the drives get tau_D = f_D r_d.

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0-3 | f_D,1..4 (N) | ``residual_scale a_i`` (20 N) | ``command_scale a_i`` (150 N) |

    The command is then clipped to [0, f_max]; after the failure, in ``"nmpc"`` mode the
    broken cable's drive gets no torque (the emergency controller knows of the failure).

    ## Observation space (Box(-inf, inf, (24,)), float32)

    | i | name | meaning | scale |
    |---|---|---|---|
    | 0-1 | x, y | platform position r_p minus the start pose | / 0.5 m |
    | 2-3 | vx, vy | platform velocity | / 1 m/s |
    | 4-7 | f_1..f_4 | measured cable forces (last physics step) | / f_max |
    | 8-11 | dtheta_1..4 | drum velocities | / 50 rad/s |
    | 12-15 | fc_1..fc_4 | the classical command f_D | / f_max |
    | 16-19 | broken_1..4 | 1 for a broken cable (ideal failure detection) | 1 |
    | 20 | in_sew | 1 if r_p is in the current static equilibrium workspace | 1 |
    | 21 | since_break | time since the failure (0 before) | / 1 s |
    | 22 | speed | platform speed | / 1 m/s |
    | 23 | phase | t / duration | 1 |

    ## Reward (per control step dt = 0.5 ms)

    ``motion = -(|v| / 1 m/s)^2 dt`` after the failure (bring the platform to rest quickly),
    ``outside = -outside_penalty dt`` while r_p is outside the post-failure workspace,
    ``slack = -slack_penalty (share of intact cables slack) dt``, ``force_peak =
    -force_penalty sum_i max(0, peak f_i / f_max - 1) dt`` (peaks over the physics steps),
    ``effort = -effort_weight sum_i (u_i / f_max)^2 dt`` and ``crash = -crash_penalty`` once.

    ## Version History

    * v0: initial version; task, action_delay, sensor_noise_std and info['cost'] added; the
      default (paper) episode is unchanged.
    """

    def __init__(
        self,
        controller: str = "nmpc",
        action_mode: str = "residual",
        start=(-0.35, 0.65),
        start_range: float = 0.0,
        break_time: float = 0.25,
        break_time_range=None,
        broken_cable=1,
        duration: float = 4.0,
        nmpc_horizon: int = 1,
        nmpc_blocks: int = 1,
        nmpc_w_static: float = 0.0,
        nmpc_w_target: float = 0.0,
        nmpc_solver: str = "daqp",
        nmpc_max_iter: int = 1000,
        apd_structure_at: str = "desired",
        apd_on_infeasible: str = "zero",
        drum_viscous_friction: float = 0.05,
        damper_may_push: bool = False,
        control_dt: float = 5e-4,
        physics_dt: float = 1.0 / 16000.0,
        residual_scale=20.0,
        command_scale=150.0,
        effort_weight: float = 0.01,
        outside_penalty: float = 1.0,
        slack_penalty: float = 1.0,
        force_penalty: float = 100.0,
        crash_penalty: float = 10.0,
        render_mode: str | None = None,
        sensor_noise_std: float = 0.0,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, controller, action_mode, start, start_range, break_time, break_time_range,
            broken_cable, duration, nmpc_horizon, nmpc_blocks, nmpc_w_static, nmpc_w_target,
            nmpc_solver, nmpc_max_iter, apd_structure_at, apd_on_infeasible, drum_viscous_friction,
            damper_may_push, control_dt, physics_dt,
            residual_scale, command_scale, effort_weight, outside_penalty, slack_penalty,
            force_penalty, crash_penalty, render_mode, sensor_noise_std, task, action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_choice("controller", controller, CONTROLLERS)
        for name, v in (("start_range", start_range), ("effort_weight", effort_weight),
                        ("outside_penalty", outside_penalty), ("slack_penalty", slack_penalty),
                        ("force_penalty", force_penalty), ("crash_penalty", crash_penalty),
                        ("break_time", break_time), ("sensor_noise_std", sensor_noise_std)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if not np.isfinite(duration) or duration <= 0:
            raise ValueError(f"duration must be finite and > 0, got {duration!r}")
        if break_time_range is not None:
            lo, hi = (float(b) for b in break_time_range)
            if not (0 <= lo <= hi < duration):
                raise ValueError(
                    f"break_time_range must satisfy 0 <= lo <= hi < duration, got {break_time_range}")
        check_choice("broken_cable", broken_cable, (1, 2, 3, 4, "random"))
        self.controller_name = controller
        self.params = CdprParams(mu_viscous=float(drum_viscous_friction),
                                 damper_may_push=bool(damper_may_push))
        self.robot = CableRobot(self.params, SimParams(physics_dt=physics_dt), start=start)
        self.mj_model, self.mj_data = self.robot.model, self.robot.data
        p = self.params
        self.nominal_start = np.asarray(start, dtype=float)
        self.start_range = float(start_range)
        self.break_time, self.break_time_range = float(break_time), break_time_range
        self.broken_cable_choice = broken_cable
        self.duration = float(duration)
        self.apd = AugmentedPD(p.anchor_matrix, p.mass, p.f_min, p.f_max, ApdGains(),
                               structure_at=apd_structure_at, on_infeasible=apd_on_infeasible)
        self._apd_hold = AugmentedPD(p.anchor_matrix, p.mass, p.f_min, p.f_max, ApdGains(),
                                     structure_at=apd_structure_at, on_infeasible="clip")
        self.nmpc = EmergencyNmpc(p.anchor_matrix, p.mass, NmpcSettings(
            dt=control_dt, f_min=p.f_min, f_max=p.f_max, horizon=int(nmpc_horizon),
            n_blocks=int(nmpc_blocks), w_static=float(nmpc_w_static), w_target=float(nmpc_w_target),
            solver=nmpc_solver, max_iter=int(nmpc_max_iter)))
        self.effort_weight, self.outside_penalty = float(effort_weight), float(outside_penalty)
        self.slack_penalty, self.force_penalty = float(slack_penalty), float(force_penalty)
        self.crash_penalty = float(crash_penalty)
        self.sensor_noise_std = float(sensor_noise_std)
        self._platform_body = self.mj_model.body("platform").id
        self.plant_mass = p.mass
        self.workspace_pre = static_workspace(p)
        obs_names = ("x", "y", "vx", "vy", "f_1", "f_2", "f_3", "f_4", "dtheta_1", "dtheta_2",
                     "dtheta_3", "dtheta_4", "fc_1", "fc_2", "fc_3", "fc_4", "broken_1", "broken_2",
                     "broken_3", "broken_4", "in_sew", "since_break", "speed", "phase")
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt, n_steps=int(round(duration / control_dt)),
            action_mode=action_mode, command_names=("f_D1", "f_D2", "f_D3", "f_D4"),
            residual_scale=residual_scale, command_scale=command_scale, command_limit=None,
            obs_names=obs_names, render_mode=render_mode, task=task, action_delay=action_delay,
        )
        self._f_scale = p.f_max
        self._reset_buffers()
        self._hold_cache: dict = {}

    def _reset_buffers(self) -> None:
        self.metrics = EpisodeMetrics(self.control_dt, ("vx", "vy"), ("f_D1", "f_D2", "f_D3", "f_D4"))
        self._log: list[np.ndarray] = []  # t, x, y, vx, vy, peak f (4), slack steps (4), theta' (4)
        self._solve_ns: list[int] = []
        self._peak = np.zeros(4)
        self._slack = np.zeros(4)
        self.crash_time = float("nan")
        self.failed = False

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
            self.plant_mass = self.params.mass
        # the plant's mass (a payload) is set on every reset, so the paper task gets m_p back
        self.mj_model.body_mass[self._platform_body] = self.plant_mass
        self.workspace_post = static_workspace(self.params, broken=(self.cable,))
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
        self.robot.set_state(r0, theta=theta0, torque=f0 * self.params.r_drum)
        self.apd.reset()
        self.nmpc.reset()
        self._reset_buffers()
        self._last_command = f0.copy()

    # ---- control ------------------------------------------------------------------
    def _scenario_classical_command(self) -> np.ndarray:
        t = self.time
        rob = self.robot
        if not self.failed and t >= self.t_break - 1e-12:
            rob.break_cable(self.cable)  # the cable model's output becomes zero (Section 5.2)
            self.failed = True
            if self.controller_name == "nmpc":
                keep = [i for i in range(4) if i != self.cable]
                target = (self.workspace_post.nearest_inside(rob.position())
                          if self.nmpc.settings.horizon > 1 else None)
                self.nmpc.start(keep, self._last_command[keep], target=target)
        r_meas = rob.data.qpos[0:2].copy()  # the pose measurement (Section 5.3: ideal by default)
        if self.sensor_noise_std > 0:
            r_meas += self.np_random.normal(0.0, self.sensor_noise_std, 2)
        self._r_meas = r_meas
        if self.failed and self.controller_name == "nmpc":
            t0 = time.perf_counter_ns()
            fs = self.nmpc.command(r_meas, rob.data.qvel[0:2])
            self._solve_ns.append(time.perf_counter_ns() - t0)
            f = np.zeros(4)
            f[self.nmpc.active] = fs
        else:
            l_meas, ld_meas = rob.measured_lengths()
            if self.sensor_noise_std > 0:  # the drum encoders' lengths (Section 4.2)
                l_meas = l_meas + self.np_random.normal(0.0, self.sensor_noise_std, 4)
            zero = np.zeros(4)
            f = self.apd.command(l_meas, ld_meas, self.r_des, rob.l_free0, zero, r_meas=r_meas, t=t)
        self._last_command = f
        ws = self.workspace_post if self.failed else self.workspace_pre
        self._in_sew_now = ws.contains(r_meas)  # for this step's reward and observation
        return f

    def _actuator_command(self, command: np.ndarray) -> np.ndarray:
        """Cable forces clipped to [0, f_max] (N); the broken drive idles under the NMPC."""
        f = np.clip(command, 0.0, self.params.f_max)
        if self.failed and self.controller_name == "nmpc":
            f[self.cable] = 0.0
        return f

    def _advance_physics(self, u: np.ndarray, t0: float) -> None:
        self._scenario_record(u, t0)
        self._peak, self._slack, crashed = self.robot.advance(u * self.params.r_drum, self.n_substeps)
        if crashed and not np.isfinite(self.crash_time):
            self.crash_time = t0 + self.control_dt
        rob = self.robot
        d = rob.data
        self._log.append(np.concatenate([[t0 + self.control_dt], d.qpos[0:2], d.qvel[0:2], self._peak,
                                         self._slack, d.qvel[2:6], d.qpos[2:6], rob.forces]))

    # ---- task ---------------------------------------------------------------------
    def _in_sew(self) -> bool:
        """Whether the platform is in the current SEW (evaluated with the classical command)."""
        return self._in_sew_now

    def _scenario_observation(self) -> np.ndarray:
        rob = self.robot
        d = rob.data
        v = d.qvel[0:2]
        raw = np.concatenate([
            (self._r_meas - self.nominal_start) / 0.5, v, rob.forces / self._f_scale,
            d.qvel[2:6] / 50.0, self.classical_command / self._f_scale, rob.broken.astype(float),
            [float(self._in_sew()), max(0.0, self.time - self.t_break) if self.failed else 0.0,
             float(np.hypot(v[0], v[1])), self.time / self.duration],
        ])
        return raw.astype(np.float32)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, self.robot.data.qvel[0:2], command)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        dt = self.control_dt
        v = self.robot.data.qvel[0:2]
        intact = ~self.robot.broken
        f_max = self.params.f_max
        return {
            "motion": -float(v @ v) * dt if self.failed else 0.0,
            "outside": -self.outside_penalty * dt if (self.failed and not self._in_sew()) else 0.0,
            "slack": float(-self.slack_penalty * float(self._slack[intact].sum())
                           / (self.n_substeps * intact.sum()) * dt),
            "force_peak": -self.force_penalty * float(np.maximum(self._peak / f_max - 1.0, 0.0).sum()) * dt,
            "effort": -self.effort_weight * float(((command / f_max) ** 2).sum()) * dt,
            "crash": -self.crash_penalty if self.robot.crashed else 0.0,
        }

    def _scenario_terminated(self) -> bool:
        return bool(self.robot.crashed)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """Per step, 1 if violated: ``crash`` (the platform touched the frame), ``slack`` (an intact
        cable at zero force on some physics step: the paper keeps f >= f_min > 0 in operation,
        Section 2.2), ``force_limit`` (a measured cable force above f_max = 150 N, parameter set (20):
        "should not be surpassed"). The paper's own NMPC episode violates the last two (Section 5.4:
        cables 3 and 4 go slack, impulses 20 N and 50 N over f_max)."""
        intact = ~self.robot.broken
        return {"crash": float(self.robot.crashed),
                "slack": float(bool(np.any(self._slack[intact] > 0))),
                "force_limit": float(bool(np.any(self._peak > self.params.f_max)))}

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
        out["f_peak_over_fmax"] = max(0.0, max(out[f"f_peak_{i + 1}"] for i in range(4)) - self.params.f_max)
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
        at = structure_matrix(self.params.anchor_matrix[:, keep], end)
        out["final_statically_feasible"] = float(  # the exact test: some forces in the box hold it
            statically_feasible(at, -self.plant_mass * GRAVITY, self.params.f_min, self.params.f_max))
        out["apd_fault_time"] = self.apd.fault_time
        ns = np.array(self._solve_ns, dtype=float) * 1e-3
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
                load = min(float(rob.forces[i]) / self.params.f_max, 1.0)
                end = platform
                rgba = (0.55, 0.55, 0.55, 1) if load <= 0 else (0.95 - 0.4 * load, 0.55 * (1 - load), 0.1, 1)
            self._scene_add(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, rgba, start=anchor, end=end, width=0.004)
