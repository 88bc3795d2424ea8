"""ScaraIsoPath-v0: the RRPR SCARA tracking the ISO 9283 cube path under PD / PDD^1/2."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fo_envs.controllers.pdd import PDD_CONTROLLERS
from fo_envs.controllers.position_schemes import SCHEMES, RrprPositionController
from fo_envs.core.contract import ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.envs.rrpr.gains import (
    ALPHA_MAX,
    GAIN_SETS,
    SAMPLING_T,
    TABLE_III,
    WN,
    cartesian_gains,
    table_iii_tuning,
)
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
#: joint space: units of axis i's position (joint 3 is the prismatic quill)
_JOINT_UNITS = ("rad", "rad", "m", "rad")
_PDD_INPUT = ("the PDD's input: q_d - q (joint), J^-1 (x_d - x) (inverse_jacobian), "
              "x_d - x (transpose_jacobian: x, y, z in m, theta in rad)")


#: the per-axis observation entries of the controller's vectors, in _scenario_obs_values' order
_OBS_VECTOR_NAMES = tuple(f"{prefix}_{i}" for prefix in ("ec", "dec", "hdec", "q", "dq", "tau_c")
                          for i in range(1, 5)) + ("e_x", "e_y", "e_z", "e_theta", "v_ref_x", "v_ref_y",
                                                   "v_ref_z")


class RrprSample(NamedTuple):
    """The latest sample (``ScaraIsoPathEnv.sample``): the reference, the controller's measured error
    and MuJoCo's true error at instant ``t``, read by the observation, reward, termination, cost and
    the next step's metrics sample (the state is unchanged until that step's physics)."""

    t: float  #: the sample's time (s)
    x_d: np.ndarray  #: the reference [x, y, z, theta] at t
    v_d: np.ndarray  #: its velocity
    measured_error: np.ndarray  #: ``measured_error()``: x_d - x(q), q as measured
    error: np.ndarray  #: ``tracking_error(t)``: the true x_d - x of point E (m)
    error_norm: float  #: |error| (m)
    error_sq: float  #: |error|^2 (m^2), ``error @ error``


def _per_axis(prefix: str, unit_suffix: str, scale: str, meaning: str) -> tuple[ObsField, ...]:
    return tuple(ObsField(f"{prefix}_{i}", u + unit_suffix, scale, meaning)
                 for i, u in enumerate(_JOINT_UNITS, start=1))


class ScaraIsoPathEnv(ControlledEnv):
    """RRPR SCARA (Table II) along the ISO 9283 path under PD / PDD^1/2 (Bruzzone & Bozzini).

    ## Description

    The default episode is the paper's case: the rectangle A'B'C'D' of Table II (Section 4;
    ``path_order="perimeter"``, or the listed bow-tie A'C'B'D' with ``"listed"``) from A' at
    constant speed ``speed`` (0.25 or 0.5 m/s) and constant orientation theta = 0, then
    ``t_rest`` = 1 s at rest at A'; T = 0.01 s, wn = 10 rad/s, alpha_max = 10 pi rad/s^2,
    Table III's gain set (``a`` PD, ``f`` PDD^1/2 by default; ``xi`` overrides its xi, e.g.
    with ``tune_xi``'s), gravity compensated exactly, in one of three ``scheme``: joint
    (Figure 4), inverse Jacobian (Figure 5, the default) or transpose Jacobian (Figure 6, with
    the Cartesian gains ``kp``, ``kd``, ``khd``).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``:

    | i | actuator | residual mode (default) | direct mode |
    |---|---|---|---|
    | 0, 1, 3 | joints 1, 2, 4 (N m) | adds ``residual_scale[i] * a_i`` | ``command_scale[i] * a_i`` |
    | 2 | joint 3, the quill (N) | adds ``residual_scale[2] * a_2`` | ``command_scale[2] * a_2`` |

    Defaults: residual_scale = 0.1 tau_max, command_scale = the actuator limit
    tau_max + |G| (G only on joint 3); the applied command is clipped at that limit.

    ## Observation Space

    ``Box(-inf, inf, (32,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    ``measured_joint_positions`` is the q the controller saw at the latest sample (with the sensor
    noise); ``measured_error()`` is x_d - x(q) from it, observed as ``e_*``.

    ## Rewards

    ``tracking = -(|e_xyz| / 1 cm)^2 T``; ``effort = -effort_weight sum_i ((tau_i - G_i) /
    tau_max_i)^2 T``; ``saturation = -saturation_weight (number of actuators at their PDD
    limit |tau_i - G_i| >= tau_max_i) T``; ``safety = -100`` when |e| exceeds
    ``max_tracking_error`` (the episode then terminates). e is the true error of MuJoCo's site
    E (``tracking_error``). They sum to the reward (``info["reward_terms"]``).

    ## Starting State

    At rest at A'. ``task="benchmark"`` draws (``env.task_conditions``, the reset info's
    ``"conditions"``) the speed, uniform in BENCHMARK_SPEED = 0.25-0.5 m/s (the paper's two
    speeds), the payload at point E, uniform in BENCHMARK_PAYLOAD = 0-2 kg (in MuJoCo only: the
    controller's gravity compensation and tuning keep Table II's masses), and the path order,
    ``"perimeter"`` or ``"listed"``. The observation holds the reference (v_ref / the
    constructor's ``speed``), never the payload. ``reset`` takes no options.

    ## Episode End

    Truncated when the path and ``t_rest`` are done (the benchmark's episodes last 633-1306
    steps); terminated when |x_d - x| > ``max_tracking_error`` or on divergence.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``tracking_limit``: |x_d - x| > ``max_tracking_error``; ``stroke_limit``: the quill at an
    end of its stroke Q3_RANGE = [0, 0.8] m (the end stop; the paper gives no stroke).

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
      construction (types, NaN, inf, bounds, lengths; ``gravity``, ``gravity_compensation``,
      ``metrics_every_substep`` must be bools and ``elbow`` not a bool, where any truthy value
      passed); ``reset`` refuses options (it ignored them). Every episode is bit-identical
      (tests/envs/test_rrpr_contract.py).
    """

    controllers = PDD_CONTROLLERS
    batched = "fo_envs.envs.rrpr.batched:ScaraIsoPathBatch"
    default_controller = "pdd"
    command_names = ("tau_1", "tau_2", "tau_3", "tau_4")
    obs_fields = (
        *(ObsField(f"e_{c}", u, "0.01", "x_d - x(q) of point E, q as measured (plus `sensor_noise_std`)")
          for c, u in (("x", "m"), ("y", "m"), ("z", "m"), ("theta", "rad"))),
        *_per_axis("ec", "", "0.01", _PDD_INPUT),
        *_per_axis("dec", "/s", "0.1", "its backward difference (eq. 3)"),
        *_per_axis("hdec", " s^-1/2", "0.1", "its half derivative (eq. 2)"),
        *_per_axis("q", "", "1", "joint position minus that at A'"),
        *_per_axis("dq", "/s", "1", "joint velocity"),
        *(ObsField(f"tau_c_{i}", u, f"command_scale[{i - 1}]",
                   "the classical command (with gravity compensation)")
          for i, u in enumerate(("N m", "N m", "N", "N m"), start=1)),
        *(ObsField(f"v_ref_{c}", "m/s", "speed", "path velocity") for c in "xyz"),
        ObsField("phase", "1", "1", "t / duration (the path and t_rest)"),
    )
    scenario_params = (
        Param("scheme", str, "inverse_jacobian", "joint (Figure 4), inverse Jacobian (Figure 5) or "
              "transpose Jacobian (Figure 6)", choices=SCHEMES),
        Param("gain_set", str, None, "Table III's (xi, gamma) of the joint schemes; None: 'a' for the PD, "
              "'f' for the PDD^1/2", choices=GAIN_SETS, optional=True),
        Param("speed", float, 0.25, "the path's constant speed (the paper: 0.25, 0.5)", unit="m/s", gt=0),
        Param("xi", float, None, "overrides Table III's xi (joint schemes only); None: gain_set's",
              gt=0, optional=True),
        Param("path_order", str, "perimeter", "`perimeter`: A'B'C'D'A'; `listed`: the bow-tie A'C'B'D'A'",
              choices=tuple(PATH_ORDERS)),
        Param("kp", float, None, "Cartesian Kp on x, y, z (transpose_jacobian only); None: 800",
              unit="N/m", ge=0, optional=True),
        Param("kd", float, None, "Cartesian Kd on x, y, z (transpose_jacobian only); None: 200",
              unit="N s/m", ge=0, optional=True),
        Param("khd", float, None, "Cartesian Khd on x, y, z (transpose_jacobian only); None: 0 for the PD, "
              "100 for the PDD^1/2", unit="N s^1/2/m", ge=0, optional=True),
        Param("wn", float, WN, "natural frequency of the decoupled tuning (eq. 5: Kp_i = J_i wn^2)",
              unit="rad/s", gt=0),
        Param("alpha_max", float, ALPHA_MAX, "acceleration limit: tau_max_i = J_i alpha_max (eq. 6; "
              "alpha_max (l1 + l2) for the quill)", unit="rad/s^2", gt=0),
        Param("gravity", bool, True, "gravity in MuJoCo (False: none, and no compensation)"),
        Param("gravity_compensation", bool, True, "the controller adds G (exact compensation)"),
        Param("elbow", float, 1.0, "the elbow branch at A': +1 (q2 > 0) or -1 (q2 < 0)", choices=(1.0, -1.0)),
        Param("t_rest", float, 1.0, "time at rest at A' after the path", unit="s", gt=0),
        SHARED["control_dt"].replace(default=SAMPLING_T, meaning="T, the sampling period, one env step"),
        SHARED["physics_dt"].replace(default=0.001),
        SHARED["residual_scale"].replace(default=None, optional=True, unit="N m (N for the quill)",
                                         meaning="command per unit of residual action; None: 0.1 tau_max"),
        SHARED["command_scale"].replace(default=None, optional=True, unit="N m (N for the quill)",
                                        meaning="command per unit of direct action; None: the actuator "
                                        "limit tau_max + |G|"),
        SHARED["effort_weight"].replace(default=0.01),
        Param("saturation_weight", float, 0.1, "weight of the saturation term of the reward", ge=0),
        Param("max_tracking_error", float, 0.2, "|x_d - x| beyond it ends the episode (safety term)",
              unit="m", gt=0),
        SHARED["sensor_noise_std"].replace(
            unit="rad (m for the quill)",
            meaning="Gaussian noise on the joint positions the controller measures (from the env's "
            "np_random)"),
        Param("metrics_every_substep", bool, False, "one metrics sample per physics step, not per "
              "control step (slower)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        gain_set = DEFAULT_GAIN_SET[kw.controller] if kw.gain_set is None else kw.gain_set
        if kw.controller == "pd" and gain_set != "a":
            raise ValueError(f"gain_set {gain_set!r} is a PDD^1/2 set (gamma = {TABLE_III[gain_set][1]}); "
                             "the PD is gain set 'a'; use controller='pdd' for sets 'b'-'f'")
        if kw.controller == "pdd" and gain_set == "a":
            raise ValueError("gain set 'a' is the PD (gamma = 0); use controller='pd', or gain_set 'b'-'f'")
        if kw.scheme != "transpose_jacobian" and any(v is not None for v in (kw.kp, kw.kd, kw.khd)):
            raise ValueError(f"kp, kd, khd are the transpose-Jacobian scheme's Cartesian gains; scheme "
                             f"{kw.scheme!r} is tuned by gain_set (Table III)")
        if kw.xi is not None and kw.scheme == "transpose_jacobian":
            raise ValueError(f"xi overrides Table III's xi of the joint schemes, got xi={kw.xi!r} with "
                             f"scheme {kw.scheme!r}")

    def _scenario_build(self, kw) -> ScenarioSetup:
        self.scheme = kw.scheme
        self.gain_set = DEFAULT_GAIN_SET[kw.controller] if kw.gain_set is None else kw.gain_set
        self.arm = RrprScara()
        if not kw.gravity:
            self.arm.model.opt.gravity[:] = 0.0
        self.gravity_on, self.gravity_compensation = kw.gravity, kw.gravity_compensation
        p = self.arm.params
        #: the paper task's path (``speed``, ``path_order``); ``path`` is the episode's
        self.paper_path = self.path = IsoPath(kw.speed, kw.path_order, t_rest=kw.t_rest)
        self.theta_d = 0.0
        self.elbow = float(kw.elbow)
        self.q_start = self.arm.inverse_kinematics([*self.path.vertices[0], self.theta_d], self.elbow)
        self.inertias = p.equivalent_inertias()
        self.tuning = table_iii_tuning(self.inertias, self.gain_set, wn=kw.wn, alpha_max=kw.alpha_max,
                                       reach=p.l1 + p.l2, xi=kw.xi)
        self.tau_max = self.tuning.tau_max
        if kw.scheme == "transpose_jacobian":
            t = self.tuning  # rotational gains: joint 4's decoupled gains (not influential)
            self.gains = cartesian_gains(kw.controller, kw.kp, kw.kd, kw.khd, (t.kp[3], t.kd[3], t.khd[3]))
        else:
            self.gains = (self.tuning.kp, self.tuning.kd, self.tuning.khd)
        self.controller = RrprPositionController(kw.scheme, *self.gains, tau_max=self.tau_max,
                                                 dt=kw.control_dt)
        #: G the controller adds (N m, N on the quill): the model's gravity vector, or zero without
        #: compensation or gravity
        self.compensation_torque = (self.arm.gravity() if (kw.gravity_compensation and kw.gravity)
                                    else np.zeros(4))
        self.actuator_limit = self.tau_max + np.abs(self.arm.gravity())
        self.saturation_weight, self.max_tracking_error = kw.saturation_weight, kw.max_tracking_error
        self._bind_float_constants()
        #: q (rad, m on the quill) as the controller measured it at the latest sample (with the noise)
        self.measured_joint_positions = self.q_start.copy()
        #: the latest sample (None before the first reset)
        self.sample: RrprSample | None = None
        command_scale = self.actuator_limit if kw.command_scale is None else kw.command_scale
        per_actuator = np.broadcast_to(np.asarray(command_scale, dtype=float), (4,))
        return ScenarioSetup(
            model=self.arm.model, data=self.arm.data, n_steps=int(round(self.path.duration / kw.control_dt)),
            residual_scale=0.1 * self.tau_max if kw.residual_scale is None else kw.residual_scale,
            command_scale=command_scale, command_limit=self.actuator_limit,
            metrics_every_substep=kw.metrics_every_substep,
            obs_scales={"0.01": _E_SCALE, "0.1": _DE_SCALE, "1": 1.0, "speed": self.path.speed,
                        **{f"command_scale[{i}]": float(s) for i, s in enumerate(per_actuator)}},
        )

    def _bind_float_constants(self) -> None:
        """Floats of the per-actuator constants, for the per-step hooks' arithmetic (built once; the
        arrays are made read-only so that the two cannot drift apart). The limit is
        ``_pdd_saturated``'s."""
        for v in (self.compensation_torque, self.tau_max, self.q_start):
            v.flags.writeable = False
        self._compensation, self._tau_max = self.compensation_torque.tolist(), self.tau_max.tolist()
        self._saturation_limit = (self.tau_max * (1.0 - 1e-9)).tolist()
        self._q_start = self.q_start.tolist()

    # ---- reference --------------------------------------------------------------
    #: (path, t, path(t)): the latest value of ``_path_at``
    _path_memo = (None, None, None)

    def _path_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``self.path(t)``, computed once per instant (a step asks for the same t up to 7 times)."""
        path, t_memo, value = self._path_memo
        if path is not self.path or t_memo != t:
            value = self.path(t)
            self._path_memo = (self.path, t, value)
        return value

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """x_d(t) = [x, y, z, theta] and its velocity."""
        pos, vel = self._path_at(t)
        # from lists of floats: cheaper than unpacking the arrays into numpy scalars (same values)
        return np.array([*pos.tolist(), self.theta_d]), np.array([*vel.tolist(), 0.0])

    def tracking_error(self, t: float) -> np.ndarray:
        """True translational error x_d(t) - x of point E (m), from MuJoCo's site."""
        return self._path_at(t)[0] - self.arm.end_effector_position()

    def _sample_at(self, t: float) -> RrprSample | None:
        """``sample`` if it is of instant ``t`` (no physics step since: the next step's first metrics
        sample), else None."""
        s = self.sample
        return s if s is not None and s.t == t else None

    def measured_error(self) -> np.ndarray:
        """x_d - x(q) = [e_x, e_y, e_z, e_theta] now, from the measured joints (the observed e)."""
        return self.reference(self.time)[0] - self.arm.forward_kinematics(self.measured_joint_positions)

    # ---- episode hooks ------------------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        return {"speed": float(rng.uniform(*BENCHMARK_SPEED)),
                "payload": float(rng.uniform(*BENCHMARK_PAYLOAD)),
                "path_order": BENCHMARK_PATH_ORDERS[int(rng.integers(len(BENCHMARK_PATH_ORDERS)))]}

    def _scenario_reset(self, options) -> None:
        c = self.task_conditions
        if c:  # the path starts at A' in either order, so q_start holds
            self.path = IsoPath(c["speed"], c["path_order"], t_rest=self.path.t_rest)
        else:
            self.path = self.paper_path
        self.n_steps = int(round(self.path.duration / self.control_dt))
        payload = c.get("payload", 0.0)
        if payload != self.arm.payload:  # the paper task never touches the model
            self.arm.set_payload(payload)
        self.arm.set_joint_state(self.q_start)
        self.sample = None
        self.controller.reset()  # at rest on the reference before t = 0
        self.metrics = EpisodeMetrics(self.metrics_dt, ("x", "y", "z"), self.command_names)

    def _scenario_classical_command(self) -> np.ndarray:
        q = self.arm.joint_positions()
        if self.sensor_noise_std > 0:
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, 4)
        self.measured_joint_positions = q
        t = self.time
        x_d, v_d = self.reference(t)
        x_q, jac = self.arm.kinematics(q)  # forward_kinematics(q), jacobian(q): one set of sines
        measured_error = x_d - x_q  # measured_error()
        error = self._path_at(t)[0] - self.arm.end_effector_position()  # tracking_error(t)
        # |error| as np.linalg.norm computes it, sqrt(error.dot(error)) (the same bits; its wrapper
        # costs more than the arithmetic), and the square kept for the reward
        sq = float(error.dot(error))
        self.sample = RrprSample(t=t, x_d=x_d, v_d=v_d, measured_error=measured_error, error=error,
                                 error_norm=math.sqrt(sq), error_sq=sq)
        g = self.compensation_torque
        if self.scheme == "joint":
            e_q = self.arm.inverse_kinematics(x_d, self.elbow) - q
            return self.controller.command(joint_error=e_q, tau_gravity=g)
        return self.controller.command(cartesian_error=measured_error, jacobian=jac, tau_gravity=g)

    def _scenario_obs_values(self) -> dict[str, float]:
        c, s = self.controller, self.sample
        q_rel = [q - q0 for q, q0 in zip(self.measured_joint_positions.tolist(), self._q_start, strict=True)]
        values = dict(zip(_OBS_VECTOR_NAMES, [
            *c.last_error.tolist(), *c.last_derivative.tolist(), *c.last_half_derivative.tolist(), *q_rel,
            *self.arm.joint_velocities().tolist(), *self.classical_command.tolist(),
            *s.measured_error.tolist(), *s.v_d.tolist()[:3]], strict=True))
        values["phase"] = self.time / self.path.duration
        return values

    def _pdd_saturated(self, command: np.ndarray) -> np.ndarray:
        """Per actuator: at the PDD's limit, |tau_i - G_i| >= tau_max_i (the saturation term)."""
        return np.abs(command - self.compensation_torque) >= self.tau_max * (1.0 - 1e-9)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        s = self._sample_at(t)  # None after a physics step (metrics_every_substep)
        self.metrics.add(t, self.tracking_error(t) if s is None else s.error, command)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        dt = self.control_dt
        # Per actuator in Python floats, for speed: the numpy forms' IEEE operations in their order, so
        # the same bits (tests/envs/test_pdd_speed_invariants.py): np.sum of four squares adds them left
        # to right (as ``sum``), x ** 2 is x * x; the count is ``_pdd_saturated(command).sum()``.
        rel = [c - g for c, g in zip(command.tolist(), self._compensation, strict=True)]
        effort = sum([x * x for x in [r / t for r, t in zip(rel, self._tau_max, strict=True)]])
        saturated = sum([abs(r) >= lim for r, lim in zip(rel, self._saturation_limit, strict=True)])
        terms = {
            "tracking": -self.sample.error_sq / _E_SCALE**2 * dt,
            "effort": -self.effort_weight * effort * dt,
            "saturation": -self.saturation_weight * float(saturated) * dt,
        }
        if self.sample.error_norm > self.max_tracking_error:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return self.sample.error_norm > self.max_tracking_error

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``tracking_limit``: |x_d - x| > max_tracking_error (the episode ends); ``stroke_limit``:
        the quill at an end of its stroke Q3_RANGE (the end stop)."""
        q3 = self.arm.joint_positions()[2]
        lo, hi = Q3_RANGE
        return {"tracking_limit": float(self.sample.error_norm > self.max_tracking_error),
                "stroke_limit": float(not lo < q3 < hi)}

    def _scenario_info(self) -> dict:
        return {"scheme": self.scheme, "gain_set": self.gain_set, "speed": self.path.speed}

    def _scenario_metrics(self) -> dict:
        out = self.metrics.summary(settle_windows=[(self.path.t_move, np.inf)], settle_band=SETTLING_BAND)
        t, e, _ = self.metrics.arrays()
        sat = self.metrics.saturation_times(self.tau_max, offset=self.compensation_torque)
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
