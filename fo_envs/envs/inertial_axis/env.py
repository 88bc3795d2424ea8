"""InertialAxis-v0: a step of the purely inertial axis 1/(J s^2) under PD / PDD^1/2 with saturation."""

from __future__ import annotations

import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.pdd import (
    GAIN_SETS,
    PDD_CONTROLLERS,
    SETTLING_BAND,
    TABLE_I,
    PDDController,
    PDDGains,
)
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.validation import check_choice, check_time_steps
from fo_envs.envs.inertial_axis.model import InertialAxis

#: default gain set per controller (Table I): the PD is set 0, the PDD^1/2 the strongest set
DEFAULT_GAIN_SET = {"pd": 0, "pdd": 4}
#: task="benchmark": |step| (rad), uniform, either sign with probability 1/2. The paper's step
#: is "from 0 to theta_max" (Figure 2), the largest move the tuning is for: 1.25 rad, sigma =
#: alpha_max / (wn^2 |step|) = 0.25-1.26 at the defaults (docs/inertial_axis.md, "Benchmark task")
BENCHMARK_STEP = (0.25, 1.25)
#: task="benchmark": the plant's inertia over the controller's J (a load the tuning does not know),
#: log-uniform
BENCHMARK_INERTIA_RATIO = (0.8, 1.25)
#: cost "overshoot": the axis past the target by more than this fraction of the step (the paper's
#: 2 % settling band; its tuning criterion is no overshoot at all)
OVERSHOOT_LIMIT = SETTLING_BAND


class InertialAxisEnv(ControlledEnv, EzPickle):
    """Purely inertial axis under discrete PD / PDD^1/2 with output saturation (Bruzzone & Bozzini).

    Section 2 of the paper: theta/tau = 1/(J s^2) (eq. 4), sampled every T with a
    zero-order hold, u = Kp e + Kd D^1 e + Khd D^1/2 e (eqs. 2-3), tau = sat(u, J alpha_max)
    (eq. 6), Kp = J wn^2 (eq. 5), Kd and Khd from Table I's xi and gamma (eqs. 7-8). The
    episode is a step of the reference from 0 to ``step`` at t = 0, the axis at rest at 0
    before it. Defaults (the paper states none; docs/inertial_axis.md): J = 1 kg m^2,
    wn = 10 rad/s, T = 5 ms (wn T = 0.05), alpha_max = 10 pi rad/s^2, step = 1.25 rad
    (saturation level sigma = alpha_max / (wn^2 step) = 0.251), 1 s episodes.

    ## Action space (Box(-1, 1, (1,)))

    | i | name | residual mode (default) | direct mode |
    |---|---|---|---|
    | 0 | tau | adds ``residual_scale * a`` to the classical torque (N m) | ``command_scale * a`` (N m) |

    Defaults: residual_scale = 0.1 tau_max, command_scale = tau_max. The classical torque
    is already saturated (the controller's own limit); the sum is saturated again at
    tau_max = J alpha_max, the actuator's limit.

    ## Observation space (Box(-inf, inf, (8,)), float32)

    | i | name | meaning | unit, divided by |
    |---|---|---|---|
    | 0 | e | theta_r - theta (measured) | rad, / theta_s |
    | 1 | de | D^1 e, the controller's backward difference (eq. 3) | rad/s, / (wn theta_s) |
    | 2 | hde | D^1/2 e, the controller's truncated GL filter (eq. 2) | rad s^-1/2, / (wn^1/2 theta_s) |
    | 3 | theta | axis angle | rad, / theta_s |
    | 4 | dtheta | axis velocity | rad/s, / (wn theta_s) |
    | 5 | theta_r | reference | rad, / theta_s |
    | 6 | tau_c | the classical controller's (saturated) torque | N m, / tau_max |
    | 7 | phase | t / duration | 1 |

    theta_s = |step| (the largest |amplitude| of ``step_range`` if given).

    ## Reward

    ``tracking = -(e / theta_s)^2 wn T`` and ``effort = -effort_weight (tau / tau_max)^2 wn T``
    (episode sums: the nondimensional ISE and ICE); ``safety = -100`` on the step |e|
    exceeds ``max_tracking_error`` (the episode then terminates). They sum to the reward
    (``info["reward_terms"]``).

    ## Arguments (besides the paper's; all in docs/inertial_axis.md)

    * ``task``: ``"paper"`` (default), the step of ``step`` on the nominal axis, exactly as
      before; ``"benchmark"``, conditions drawn at ``reset(seed=...)`` (Starting State).
    * ``action_delay``: control periods (T) between a command and its application (0 by default).
    * ``sensor_noise_std``: Gaussian noise (rad) on the angle the controller measures, from
      ``self.np_random`` (0 by default).

    ## Starting State

    At rest at theta = 0 on theta_r = 0; the reference steps at t = 0. ``task="benchmark"``
    draws (``env.task_conditions``, the reset info's ``"conditions"``) the step, |step| uniform
    in BENCHMARK_STEP = 0.25-1.25 rad with either sign, and the plant's inertia, log-uniform in
    BENCHMARK_INERTIA_RATIO = 0.8-1.25 times ``inertia`` (the controller keeps the nominal J's
    gains and tau_max). The observation holds theta_r, never the plant's J.

    ## Episode End

    Truncated after ``duration``; terminated when |e| > ``max_tracking_error`` or on divergence.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``overshoot``: the axis past the target by more than OVERSHOOT_LIMIT = 2 % of the step (the
    paper's tuning criterion is no overshoot; 2 % is its settling band); ``tracking_limit``:
    |e| > ``max_tracking_error``.

    ## Version History

    * v0: initial version.
    * v0: task, action_delay and info['cost'] added (sensor_noise_std was already an option);
      the default (paper) episode is unchanged.
    """

    def __init__(
        self,
        controller: str = "pdd",
        gain_set: int | None = None,
        xi: float | None = None,
        gamma: float | None = None,
        action_mode: str = "residual",
        inertia: float = 1.0,
        wn: float = 10.0,
        alpha_max: float = 10.0 * np.pi,
        step: float = 1.25,
        step_range: tuple[float, float] | None = None,
        duration: float = 1.0,
        control_dt: float = 0.005,
        physics_dt: float = 0.0005,
        residual_scale: float | None = None,
        command_scale: float | None = None,
        effort_weight: float = 0.01,
        max_tracking_error: float | None = None,
        sensor_noise_std: float = 0.0,
        metrics_every_substep: bool = False,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, controller, gain_set, xi, gamma, action_mode, inertia, wn, alpha_max, step,
            step_range, duration, control_dt, physics_dt, residual_scale, command_scale,
            effort_weight, max_tracking_error, sensor_noise_std, metrics_every_substep, render_mode,
            task, action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_choice("controller", controller, PDD_CONTROLLERS)
        if gain_set is None:
            gain_set = DEFAULT_GAIN_SET[controller]
        check_choice("gain_set", gain_set, GAIN_SETS)
        if controller == "pd" and gain_set != 0:
            raise ValueError(f"gain_set {gain_set} is a PDD^1/2 set (gamma = {TABLE_I[gain_set][1]}); "
                             "the PD is gain set 0; use controller='pdd' for sets 1-4")
        if controller == "pdd" and gain_set == 0:
            raise ValueError("gain set 0 is the PD (gamma = 0); use controller='pd', or gain_set 1-4")
        if controller == "pd" and gamma not in (None, 0, 0.0):
            raise ValueError(f"the PD has gamma = 0, got gamma={gamma!r}; use controller='pdd'")
        for name, v in (("inertia", inertia), ("wn", wn), ("alpha_max", alpha_max),
                        ("duration", duration)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if not (np.isfinite(step) and step != 0):
            raise ValueError(f"step must be a finite, nonzero amplitude (rad), got {step!r}")
        if step_range is not None:
            lo, hi = step_range
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi and not (lo <= 0 <= hi)):
                raise ValueError(f"step_range must be (lo, hi), lo <= hi, not containing 0 (rad), "
                                 f"got {step_range!r}")
            if task == "benchmark":
                raise ValueError("step_range draws the step of the paper task; task='benchmark' draws its "
                                 f"own step (|step| in {BENCHMARK_STEP} rad, either sign): pass one of them")
        for name, v in (("effort_weight", effort_weight), ("sensor_noise_std", sensor_noise_std)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        self.controller_name = controller
        self.gain_set = int(gain_set)
        xi_paper, gamma_paper = TABLE_I[self.gain_set]
        self.xi = float(xi_paper if xi is None else xi)
        self.gamma = float(gamma_paper if gamma is None else gamma)
        self.axis = InertialAxis(inertia)
        self.mj_model, self.mj_data = self.axis.model, self.axis.data
        self.inertia, self.wn, self.alpha_max = float(inertia), float(wn), float(alpha_max)
        self.tau_max = self.inertia * self.alpha_max  # eq. 6
        self.gains = PDDGains.from_nondimensional(self.inertia, self.wn, self.xi, self.gamma)
        self.controller = PDDController.from_gains(self.gains, dt=control_dt, tau_max=self.tau_max)
        self.step_amplitude = float(step)
        self.step_range = None if step_range is None else (float(step_range[0]), float(step_range[1]))
        self.theta_scale = abs(self.step_amplitude) if step_range is None else max(map(abs, step_range))
        self.duration = float(duration)
        self.effort_weight = float(effort_weight)
        self.max_tracking_error = (4.0 * self.theta_scale if max_tracking_error is None
                                   else float(max_tracking_error))
        if not self.max_tracking_error > 0:
            raise ValueError(f"max_tracking_error must be > 0 rad, got {max_tracking_error!r}")
        self.sensor_noise_std = float(sensor_noise_std)
        obs_names = ("e", "de", "hde", "theta", "dtheta", "theta_r", "tau_c", "phase")
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt,
            n_steps=int(round(self.duration / control_dt)), action_mode=action_mode,
            command_names=("tau",),
            residual_scale=0.1 * self.tau_max if residual_scale is None else residual_scale,
            command_scale=self.tau_max if command_scale is None else command_scale,
            command_limit=self.tau_max, obs_names=obs_names, render_mode=render_mode,
            metrics_every_substep=metrics_every_substep, task=task, action_delay=action_delay,
        )
        s, w = self.theta_scale, self.wn
        self._obs_scale = np.array([s, w * s, np.sqrt(w) * s, s, w * s, s, self.tau_max, 1.0])
        self.theta_r = self.step_amplitude
        self.metrics = EpisodeMetrics(self.metrics_dt, ("theta",), self.command_names)
        self._e = 0.0
        self._e_true = 0.0

    # ---- scenario hooks -----------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        step = sign * float(rng.uniform(*BENCHMARK_STEP))
        lo, hi = np.log(BENCHMARK_INERTIA_RATIO)
        return {"step": step, "inertia": self.inertia * float(np.exp(rng.uniform(lo, hi)))}

    def _scenario_reset(self, options: dict) -> None:
        c = self.task_conditions
        self.theta_r = c.get("step", self.step_amplitude)
        if self.step_range is not None:
            self.theta_r = float(self.np_random.uniform(*self.step_range))
        # the plant's J; the controller keeps the nominal J's gains. Restored for the paper task.
        plant_inertia = c.get("inertia", self.inertia)
        if plant_inertia != self.axis.inertia:
            self.axis.set_inertia(plant_inertia)
        self.axis.set_state(0.0, 0.0)
        self.controller.reset()  # at rest on theta_r = 0 before the step at t = 0
        self.metrics = EpisodeMetrics(self.metrics_dt, ("theta",), self.command_names)

    def _scenario_classical_command(self) -> np.ndarray:
        theta = self.axis.angle()
        if self.sensor_noise_std > 0:
            theta += float(self.np_random.normal(0.0, self.sensor_noise_std))
        self._e = self.theta_r - theta
        return self.controller.command(np.array([self._e]))

    def _scenario_observation(self) -> np.ndarray:
        raw = np.array([
            self._e, self.controller.last_derivative[0], self.controller.last_half_derivative[0],
            self.axis.angle(), self.axis.velocity(), self.theta_r, self.classical_command[0],
            self.time / self.duration,
        ])
        return (raw / self._obs_scale).astype(np.float32)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, [self.theta_r - self.axis.angle()], command)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        e = self._e_true = self.theta_r - self.axis.angle()
        nd_dt = self.wn * self.control_dt
        terms = {
            "tracking": -float((e / self.theta_scale) ** 2) * nd_dt,
            "effort": -self.effort_weight * float((command[0] / self.tau_max) ** 2) * nd_dt,
        }
        if abs(e) > self.max_tracking_error:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return bool(abs(self._e_true) > self.max_tracking_error)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``overshoot``: past the target by more than OVERSHOOT_LIMIT (2 %) of the step (the
        paper tunes for none); ``tracking_limit``: |e| > max_tracking_error (the episode ends)."""
        e = self.theta_r - self.axis.angle()
        return {"overshoot": float(-e * np.sign(self.theta_r) > OVERSHOOT_LIMIT * abs(self.theta_r)),
                "tracking_limit": float(abs(e) > self.max_tracking_error)}

    def _scenario_info(self) -> dict:
        return {"theta_r": self.theta_r, "xi": self.xi, "gamma": self.gamma, "gain_set": self.gain_set}

    def _scenario_metrics(self) -> dict:
        band = SETTLING_BAND * abs(self.theta_r)
        out = self.metrics.summary(settle_windows=[(0.0, np.inf)], settle_band=band)
        _, e, _ = self.metrics.arrays()
        signed = e[:, 0] * np.sign(self.theta_r)  # > 0 before the target, < 0 past it
        over = float(max(0.0, -signed.min())) if signed.size else 0.0
        out.update({
            "settling_band": band,
            "overshoot": over,
            "overshoot_pct": 100.0 * over / abs(self.theta_r),
            "saturation_time": float(self.metrics.saturation_times(self.tau_max, rtol=1e-12)[0]),
            "tau_max": self.tau_max,
        })
        return out

    def _render_camera(self):
        return "overview"
