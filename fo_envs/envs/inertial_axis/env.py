"""InertialAxis-v0: a step of the purely inertial axis 1/(J s^2) under PD / PDD^1/2 with saturation."""

from __future__ import annotations

import numpy as np

from fo_envs.controllers.pdd import PDD_CONTROLLERS, SETTLING_BAND, PDDController, PDDGains
from fo_envs.core.contract import ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.envs.inertial_axis.gains import GAIN_SETS, TABLE_I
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


class InertialAxisEnv(ControlledEnv):
    """Purely inertial axis under discrete PD / PDD^1/2 with output saturation (Bruzzone & Bozzini).

    ## Description

    Section 2 of the paper: theta/tau = 1/(J s^2) (eq. 4), sampled every T with a
    zero-order hold, u = Kp e + Kd D^1 e + Khd D^1/2 e (eqs. 2-3), tau = sat(u, J alpha_max)
    (eq. 6), Kp = J wn^2 (eq. 5), Kd and Khd from Table I's xi and gamma (eqs. 7-8). The
    episode is a step of the reference from 0 to ``step`` at t = 0, the axis at rest at 0
    before it. Defaults (the paper states none; docs/inertial_axis.md): J = 1 kg m^2,
    wn = 10 rad/s, T = 5 ms (wn T = 0.05), alpha_max = 10 pi rad/s^2, step = 1.25 rad
    (saturation level sigma = alpha_max / (wn^2 step) = 0.251), 1 s episodes.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``:

    | i | name | residual mode (default) | direct mode |
    |---|---|---|---|
    | 0 | tau | adds ``residual_scale * a`` to the classical torque (N m) | ``command_scale * a`` (N m) |

    Defaults: residual_scale = 0.1 tau_max, command_scale = tau_max. The classical torque
    is already saturated (the controller's own limit); the sum is saturated again at
    tau_max = J alpha_max, the actuator's limit.

    ## Observation Space

    ``Box(-inf, inf, (8,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    theta_s = |step| (the largest |amplitude| of ``step_range`` if given), tau_max = J alpha_max.
    ``measured_error`` is the env's e (rad) before scaling: it carries the sensor noise, theta does not.

    ## Rewards

    ``tracking = -(e / theta_s)^2 wn T`` and ``effort = -effort_weight (tau / tau_max)^2 wn T``
    (episode sums: the nondimensional ISE and ICE); ``safety = -100`` on the step |e|
    exceeds ``max_tracking_error`` (the episode then terminates). They sum to the reward
    (``info["reward_terms"]``).

    ## Starting State

    At rest at theta = 0 on theta_r = 0; the reference steps at t = 0 to ``step`` (or to a value
    drawn uniformly in ``step_range`` from the reset seed). ``task="benchmark"`` draws
    (``env.task_conditions``, the reset info's ``"conditions"``) the step, |step| uniform in
    BENCHMARK_STEP = 0.25-1.25 rad with either sign, and the plant's inertia, log-uniform in
    BENCHMARK_INERTIA_RATIO = 0.8-1.25 times ``inertia`` (the controller keeps the nominal J's
    gains and tau_max). The observation holds theta_r, never the plant's J. ``reset`` takes no
    options.

    ## Episode End

    Truncated after ``duration``; terminated when |e| > ``max_tracking_error`` or on divergence.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``overshoot``: the axis past the target by more than OVERSHOOT_LIMIT = 2 % of the step (the
    paper's tuning criterion is no overshoot; 2 % is its settling band); ``tracking_limit``:
    |e| > ``max_tracking_error``.

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction):

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version.
    * v0: task, action_delay and info['cost'] added (sensor_noise_std was already an option);
      the default (paper) episode is unchanged.
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (types, NaN, inf, bounds, lengths; ``max_tracking_error`` must be finite);
      ``reset`` refuses options. Every episode is bit-identical (tests/envs/test_inertial_axis_contract.py).
    """

    controllers = PDD_CONTROLLERS
    default_controller = "pdd"
    batched = "fo_envs.envs.inertial_axis.batched:InertialAxisBatch"
    command_names = ("tau",)
    obs_fields = (
        ObsField("e", "rad", "theta_s", "theta_r - theta, measured (plus `sensor_noise_std`)"),
        ObsField("de", "rad/s", "wn theta_s", "D^1 e, the controller's backward difference (eq. 3)"),
        ObsField("hde", "rad s^-1/2", "wn^1/2 theta_s",
                 "D^1/2 e, the controller's truncated GL filter (eq. 2)"),
        ObsField("theta", "rad", "theta_s", "axis angle"),
        ObsField("dtheta", "rad/s", "wn theta_s", "axis velocity"),
        ObsField("theta_r", "rad", "theta_s", "reference"),
        ObsField("tau_c", "N m", "tau_max", "the classical controller's torque at this sample (saturated)"),
        ObsField("phase", "1", "1", "t / duration"),
    )
    scenario_params = (
        Param("gain_set", int, None, "Table I's (xi, gamma); None: 0 for the PD, 4 for the PDD^1/2",
              choices=GAIN_SETS, optional=True),
        Param("xi", float, None, "damping coefficient (eq. 7: Kd = 2 xi J wn); None: gain_set's",
              ge=0, optional=True),
        Param("gamma", float, None, "half-derivative coefficient (eq. 8: Khd = gamma J wn^3/2); "
              "None: gain_set's", ge=0, optional=True),
        Param("inertia", float, 1.0, "J, the inertia the controller is tuned for (and the plant's "
              "in the paper task)", unit="kg m^2", gt=0),
        Param("wn", float, 10.0, "natural frequency (eq. 5: Kp = J wn^2)", unit="rad/s", gt=0),
        Param("alpha_max", float, 10.0 * np.pi, "acceleration limit: tau_max = J alpha_max (eq. 6)",
              unit="rad/s^2", gt=0),
        Param("step", float, 1.25, "the reference's step from 0 (paper task)", unit="rad", ne=0),
        Param("step_range", float, None, "(lo, hi): the step drawn uniformly at each reset (paper task), "
              "lo <= hi, 0 not in it; None: ``step``", unit="rad", shape=2, optional=True),
        Param("duration", float, 1.0, "episode length", unit="s", gt=0),
        SHARED["control_dt"].replace(default=0.005, meaning="T, the sampling period, one env step"),
        SHARED["physics_dt"].replace(default=0.0005),
        SHARED["residual_scale"].replace(default=None, optional=True, unit="N m",
                                         meaning="torque per unit of residual action; None: 0.1 tau_max"),
        SHARED["command_scale"].replace(default=None, optional=True, unit="N m",
                                        meaning="torque per unit of direct action; None: tau_max"),
        SHARED["effort_weight"].replace(default=0.01),
        Param("max_tracking_error", float, None, "|e| beyond it ends the episode (safety term); "
              "None: 4 theta_s", unit="rad", gt=0, optional=True),
        SHARED["sensor_noise_std"].replace(unit="rad", meaning="Gaussian noise on the angle the "
                                           "controller measures (from the env's np_random)"),
        Param("metrics_every_substep", bool, False, "one metrics sample per physics step, not per "
              "control step (slower)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        gain_set = DEFAULT_GAIN_SET[kw.controller] if kw.gain_set is None else kw.gain_set
        if kw.controller == "pd" and gain_set != 0:
            raise ValueError(f"gain_set {gain_set} is a PDD^1/2 set (gamma = {TABLE_I[gain_set][1]}); "
                             "the PD is gain set 0; use controller='pdd' for sets 1-4")
        if kw.controller == "pdd" and gain_set == 0:
            raise ValueError("gain set 0 is the PD (gamma = 0); use controller='pd', or gain_set 1-4")
        if kw.controller == "pd" and kw.gamma not in (None, 0.0):
            raise ValueError(f"the PD has gamma = 0, got gamma={kw.gamma!r}; use controller='pdd'")
        if kw.step_range is not None:
            lo, hi = kw.step_range
            if not (lo <= hi and not (lo <= 0 <= hi)):
                raise ValueError(f"step_range must be (lo, hi), lo <= hi, not containing 0 (rad), "
                                 f"got {kw.step_range!r}")
            if kw.task == "benchmark":
                raise ValueError("step_range draws the step of the paper task; task='benchmark' draws its "
                                 f"own step (|step| in {BENCHMARK_STEP} rad, either sign): pass one of them")
        if round(kw.duration / kw.control_dt) < 1:
            raise ValueError(f"duration ({kw.duration} s) must last at least one control period "
                             f"(control_dt = {kw.control_dt} s)")

    def _scenario_build(self, kw) -> ScenarioSetup:
        self.gain_set = DEFAULT_GAIN_SET[kw.controller] if kw.gain_set is None else kw.gain_set
        xi_paper, gamma_paper = TABLE_I[self.gain_set]
        self.xi = xi_paper if kw.xi is None else kw.xi
        self.gamma = gamma_paper if kw.gamma is None else kw.gamma
        self.axis = InertialAxis(kw.inertia)
        self.inertia, self.wn, self.alpha_max = kw.inertia, kw.wn, kw.alpha_max
        self.tau_max = self.inertia * self.alpha_max  # eq. 6
        self.gains = PDDGains.from_nondimensional(self.inertia, self.wn, self.xi, self.gamma)
        self.controller = PDDController.from_gains(self.gains, dt=kw.control_dt, tau_max=self.tau_max)
        self.step_amplitude, self.step_range, self.duration = kw.step, kw.step_range, kw.duration
        self.theta_scale = abs(kw.step) if kw.step_range is None else max(map(abs, kw.step_range))
        self.max_tracking_error = (4.0 * self.theta_scale if kw.max_tracking_error is None
                                   else kw.max_tracking_error)
        self.theta_r = self.step_amplitude
        #: e = theta_r - the measured angle (rad, with the sensor noise) at the latest sample: the
        #: controller's input, observed as ``e``
        self.measured_error = 0.0
        s, w = self.theta_scale, self.wn
        return ScenarioSetup(
            model=self.axis.model, data=self.axis.data, n_steps=int(round(self.duration / kw.control_dt)),
            residual_scale=0.1 * self.tau_max if kw.residual_scale is None else kw.residual_scale,
            command_scale=self.tau_max if kw.command_scale is None else kw.command_scale,
            command_limit=self.tau_max, metrics_every_substep=kw.metrics_every_substep,
            obs_scales={"theta_s": s, "wn theta_s": w * s, "wn^1/2 theta_s": np.sqrt(w) * s,
                        "tau_max": self.tau_max, "1": 1.0},
        )

    # ---- episode hooks ------------------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        sign = 1.0 if rng.random() < 0.5 else -1.0
        step = sign * float(rng.uniform(*BENCHMARK_STEP))
        lo, hi = np.log(BENCHMARK_INERTIA_RATIO)
        return {"step": step, "inertia": self.inertia * float(np.exp(rng.uniform(lo, hi)))}

    def _scenario_reset(self, options) -> None:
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
        self.measured_error = self.theta_r - theta
        return self.controller.command(np.array([self.measured_error]))

    def _scenario_obs_values(self) -> dict[str, float]:
        return {"e": self.measured_error, "de": self.controller.last_derivative[0],
                "hde": self.controller.last_half_derivative[0], "theta": self.axis.angle(),
                "dtheta": self.axis.velocity(), "theta_r": self.theta_r, "tau_c": self.classical_command[0],
                "phase": self.time / self.duration}

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        self.metrics.add(t, [self.theta_r - self.axis.angle()], command)

    def _tracking_error(self) -> float:
        """theta_r - theta (rad), the true error (no sensor noise), from the current state."""
        return self.theta_r - self.axis.angle()

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        e = self._tracking_error()
        nd_dt = self.wn * self.control_dt
        terms = {
            "tracking": -float((e / self.theta_scale) ** 2) * nd_dt,
            "effort": -self.effort_weight * float((command[0] / self.tau_max) ** 2) * nd_dt,
        }
        if abs(e) > self.max_tracking_error:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return bool(abs(self._tracking_error()) > self.max_tracking_error)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``overshoot``: past the target by more than OVERSHOOT_LIMIT (2 %) of the step (the
        paper tunes for none); ``tracking_limit``: |e| > max_tracking_error (the episode ends)."""
        e = self._tracking_error()
        # np.sign(theta_r) as a float (theta_r is never 0 or NaN: checked), for speed; the same bits
        sign = 1.0 if self.theta_r > 0 else -1.0
        return {"overshoot": float(-e * sign > OVERSHOOT_LIMIT * abs(self.theta_r)),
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
