"""HybridForce2R-v0: the 2R arm in hybrid position/force control against a compliant surface."""

from __future__ import annotations

import sys
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from fo_envs.controllers.hybrid_force_position import HYBRID_CONTROLLERS, constrained_jacobian
from fo_envs.core.contract import ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics, settling_time
from fo_envs.envs.hybrid_2r.gains import hybrid_controller
from fo_envs.envs.hybrid_2r.model import (
    JOINT_MODELS,
    Hybrid2RArm,
    JointParams,
    SimParams,
    Surface,
    gravity,
)

PULSES = ("position", "force")
#: task="benchmark": the conditions' ranges (docs/hybrid_2r.md gives the reasons). The surface's
#: M, B, K span the paper's sweep (Figures 8-10), K and M log-uniformly; the offset is how far
#: the surface is from where the controller expects it (m, along the normal; + is further)
BENCHMARK_RANGES = {
    "surface_stiffness": (10.0, 200.0),  # N/m
    "surface_damping": (0.5, 2.0),  # N s/m
    "surface_mass": (1e-4, 1e-2),  # kg
    "surface_offset": (-2e-3, 2e-3),  # m
    "pulse_start": (0.05, 0.5),  # s
    "pulse_length": (0.3, 1.2),  # s
    "backlash": (0.9e-4, 3.6e-4),  # rad, h / 2 to 2 h of the paper's 1.8e-4
}
#: |pulse amplitude| by pulse kind, the sign drawn too: m (position), N (force)
BENCHMARK_PULSE = {"position": (1e-3, 4e-3), "force": (0.05, 0.3)}
#: settling band, as a fraction of the pulse amplitude
SETTLING_FRACTION = 0.02
#: the pulse's amplitude when ``pulse_amplitude`` is None: 0.1 m or 0.1 N (Tables I-II)
PAPER_PULSE_AMPLITUDE = 0.1


class Measurement(NamedTuple):
    """What the controller measures at a sample (``HybridForce2REnv.measurement``)."""

    joint_angles: np.ndarray  #: q (rad), plus ``sensor_noise_std``
    joint_velocities: np.ndarray  #: dq/dt (rad/s)
    constrained_position: np.ndarray  #: {x_c, y_c} (m) from the measured q
    contact_force: float  #: F_c (N), MuJoCo's contact force (an ideal force sensor)


def solve_2x2(a11: float, a12: float, a21: float, a22: float, b1: float, b2: float) -> tuple[float, float]:
    """x with [[a11, a12], [a21, a22]] x = [b1, b2], in floats, as LAPACK's dgesv (``np.linalg.solve``)
    computes it: partial pivoting (swap rows if |a21| > |a11|), the multiplier l = a21 (1 / a11), then
    the two triangular solves with divisions. The same bits as ``np.linalg.solve`` (tested) at a tenth
    of its cost on a 2 x 2; a singular matrix raises ``LinAlgError`` as it does."""
    if abs(a21) > abs(a11):
        a11, a12, a21, a22, b1, b2 = a21, a22, a11, a12, b2, b1
    if a11 == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    lower = a21 * (1.0 / a11) if abs(a11) >= sys.float_info.min else a21 / a11
    u22 = a22 - lower * a12
    if u22 == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    x2 = (b2 - lower * b1) / u22
    return (b1 - a12 * x2) / a11, x2


def step_response_metrics(t, r, t_on: float, t_off: float, amplitude: float,
                          band_fraction: float = SETTLING_FRACTION) -> dict:
    """Percent overshoot, steady-state error, peak time and settling time of the response
    ``r`` (deviation from the pre-pulse value) to a pulse of ``amplitude`` on [t_on, t_off).

    The final value is the last sample before t_off; PO% = 100 (peak - final) / final;
    e_ss = |amplitude - final| (the signal's unit); T_p is the time of the peak after t_on;
    T_s is when |r - final| enters ``band_fraction * |amplitude|`` for good (nan if never).
    """
    t, r = np.asarray(t, dtype=float), np.asarray(r, dtype=float)
    w = (t >= t_on) & (t < t_off)
    if not w.any():
        nan = float("nan")
        return {"po_pct": nan, "e_ss": nan, "t_peak": nan, "settling_time": nan}
    tw, rw = t[w], r[w] * np.sign(amplitude)
    final = rw[-1]
    k = int(np.argmax(rw))
    po = 100.0 * (rw[k] - final) / final if final > 0 else float("nan")
    ts = settling_time(tw, rw - final, t_on, band_fraction * abs(amplitude), t_off)
    return {"po_pct": float(max(po, 0.0)) if np.isfinite(po) else po,
            "e_ss": float(abs(abs(amplitude) - final)), "t_peak": float(tw[k] - t_on),
            "settling_time": float(ts)}


class HybridForce2REnv(ControlledEnv):
    """2R arm, hybrid position/force control: FO or PD/PI (Fonseca Ferreira & Machado 2003).

    ## Description

    The default episode is one of the paper's experiments: the arm at {x, y} = {1, 1} m
    presses on the surface (theta = pi/2, a vertical wall; M, B, K = 1e-3, 1, 1e2, eq. 3) with
    the preload F_cd = 1 N, and a rectangular pulse of 0.1 m on the position reference
    y_cd (``pulse="position"``, Table I) or of 0.1 N on the force reference F_cd (``"force"``,
    Table II) starts at 0.1 s and lasts ``pulse_length``. Ts = 1 ms; the joints are ideal, have
    dynamic backlash (eq. 7) or are flexible (eq. 8) (``joint_model``).

    ## Action Space

    ``Box(-1, 1, (2,), float32)``:

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0 | f_n: along x_c, into the surface | ``residual_scale[0] a_0`` (N) | ``command_scale[0] a_0`` (N) |
    | 1 | f_t: along y_c, along the surface | ``residual_scale[1] a_1`` (N) | ``command_scale[1] a_1`` (N) |

    The command is the Cartesian force the controller asks of the gripper, in the
    surface frame: the position loop's output (along y_c), the force loop's output plus
    the force reference (along x_c) and the gravity compensation J_c^-T G(q). The joint
    torques are tau = J_c(q_k)^T f (eq. 4), held over the control period, with J_c at the
    measured q_k (``measurement``).

    ## Observation Space

    ``Box(-inf, inf, (19,), float32)``, each entry divided by its scale (``obs_fields``); the
    operating point is the tip at {1, 1} m:

    [[OBSERVATION]]

    ``measurement`` holds what the controller measured at the latest sample, ``measured_error``
    the errors [e_y, e_f] it saw (with the sensor noise) and ``error_rate`` their backward
    difference (0 at reset).

    ## Rewards

    ``tracking = -((e_y / position_scale)^2 + (e_f / force_scale)^2) Ts`` (its sum is
    -ise in those units), ``effort = -effort_weight sum_i (tau_i / effort_scale)^2 Ts``,
    ``contact = -contact_penalty Ts`` while F_c = 0 (contact lost), ``force_peak =
    -force_penalty (F_c / force_limit - 1) Ts`` while F_c > force_limit. They sum to the
    reward (``info["reward_terms"]``).

    ## Starting State

    At rest at the operating point {1, 1} m, pushing the surface with the preload (1 N).
    ``task="benchmark"`` draws, per episode (``BENCHMARK_RANGES``, ``BENCHMARK_PULSE``): the
    surface's K (10-200 N/m, log-uniform), B (0.5-2 N s/m), M (1e-4 to 1e-2 kg, log-uniform),
    its offset from where the controller expects it (+-2 mm along the normal: the start force is
    preload - K offset), the pulse of the ``pulse`` kind (sign, 1-4 mm or 0.05-0.3 N, start
    0.05-0.5 s, length 0.3-1.2 s) and, with ``joint_model="backlash"``, the clearance h
    (0.9e-4 to 3.6e-4 rad). The observation has the references and the measurements, never
    these parameters. Ranges suit the default 2 s ``duration``. ``reset`` takes no options.

    ## Episode End

    Truncated at ``duration`` (2 s); terminated only if the simulation diverges. Losing contact
    does not end it.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``contact_lost`` (F_c = 0) plus ``force_limit`` (F_c > ``force_limit``); the episode's
    metrics sum them.

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction):

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version (registered 2026-12-13 with residual_scale 20 N and contact_penalty
      10 per second).
    * v0, changed under the same id 1.5 h later, before ids were versioned: the defaults
      residual_scale 20 -> 1000 N and contact_penalty 10 -> 1000 per second without contact;
      the reward of every episode that loses contact changed (the classical controllers' too),
      the classical trajectories did not. Under today's rule this is a v1.
    * v0: task, action_delay and info['cost'] added (sensor_noise_std was there); the default
      (paper) episode is unchanged.
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (types, NaN, inf, bounds, lengths; ``pulse_start`` before the end);
      ``reset`` refuses options. Every episode is bit-identical (tests/envs/test_hybrid_2r_contract.py).
    """

    controllers = HYBRID_CONTROLLERS
    batched = "fo_envs.envs.hybrid_2r.batched:HybridForce2RBatch"
    default_controller = "fo"
    command_names = ("f_n", "f_t")
    obs_fields = (
        ObsField("e_y", "m", "0.01", "y_cd - y_c, measured (y_c from the measured link angles)"),
        ObsField("de_y", "m/s", "0.1", "its backward difference"),
        ObsField("e_f", "N", "0.1", "F_cd - F_c, measured"),
        ObsField("de_f", "N/s", "10", "its backward difference"),
        ObsField("y_c", "m", "0.1", "position along the surface minus the operating point, measured"),
        ObsField("x_c", "m", "0.01", "position into the surface minus the operating point, measured"),
        ObsField("f_c", "N", "preload", "contact force F_c"),
        ObsField("q_1", "rad", "0.1", "link 1 angle minus the operating point, measured"),
        ObsField("q_2", "rad", "0.1", "link 2 angle minus the operating point, measured"),
        ObsField("dq_1", "rad/s", "1", "link 1 velocity"),
        ObsField("dq_2", "rad/s", "1", "link 2 velocity"),
        ObsField("gap_1", "rad", "1e-4", "motor 1 angle minus link 1 angle (0 for ideal joints)"),
        ObsField("gap_2", "rad", "1e-4", "motor 2 angle minus link 2 angle (0 for ideal joints)"),
        ObsField("f_n_c", "N", "command_scale[0]", "the classical command f_n"),
        ObsField("f_t_c", "N", "command_scale[1]", "the classical command f_t"),
        ObsField("y_ref", "m", "0.1", "y_cd, the position reference, minus the operating point"),
        ObsField("f_ref", "N", "0.1", "F_cd, the force reference, minus the preload"),
        ObsField("pulse_on", "1", "1", "1 while the pulse is on"),
        ObsField("phase", "1", "1", "t / duration"),
    )
    scenario_params = (
        Param("joint_model", str, "ideal", "`ideal` transmissions, dynamic `backlash` (eq. 7) or "
              "`flexible` joints (eq. 8)", choices=JOINT_MODELS),
        Param("pulse", str, "position", "the reference the pulse is on: y_cd (`position`, Table I) or "
              "F_cd (`force`, Table II)", choices=PULSES),
        Param("pulse_amplitude", float, None, "the pulse's height (paper task), m or N by `pulse`; "
              "None: 0.1", unit="m or N", optional=True),
        Param("pulse_start", float, 0.1, "when the pulse starts (paper task); before the end", unit="s",
              ge=0),
        Param("pulse_length", float, 1.0, "how long the pulse lasts (paper task)", unit="s", gt=0),
        Param("duration", float, 2.0, "episode length", unit="s", gt=0),
        Param("surface_theta", float, np.pi / 2, "the surface's angle theta (Figure 1; pi/2: a vertical "
              "wall)", unit="rad"),
        Param("surface_mass", float, 1e-3, "M of eq. 3 (the paper prints 1e3; docs/hybrid_2r.md)",
              unit="kg", gt=0),
        Param("surface_damping", float, 1.0, "B of eq. 3", unit="N s/m", ge=0),
        Param("surface_stiffness", float, 1e2, "K of eq. 3", unit="N/m", gt=0),
        Param("preload", float, 1.0, "F_cd at the operating point, the tip's force at rest (not in "
              "the paper)", unit="N", gt=0),
        Param("backlash", float, 1.8e-4, "h, each joint's total clearance (joint_model='backlash')",
              unit="rad", gt=0),
        Param("restitution", float, 0.8, "epsilon of eq. 7, the backlash impacts' coefficient of "
              "restitution", gt=0, le=1),
        Param("km", float, 2e6, "K_m of eq. 8, the transmission's stiffness (joint_model='flexible')",
              unit="N m/rad", gt=0),
        Param("bm", float, 1e4, "B_m of eq. 8, the motor's viscous damping (joint_model='flexible')",
              unit="N m s/rad", gt=0),
        SHARED["control_dt"].replace(default=1e-3, meaning="Ts, the controller's sampling period (the "
                                     "paper's 1 kHz), one env step"),
        SHARED["physics_dt"].replace(default=5e-5, meaning="MuJoCo's time step (50 us: what the backlash "
                                     "impacts need); control_dt must be a whole multiple of it"),
        SHARED["residual_scale"].replace(default=(1000.0, 1000.0), unit="N",
                                         meaning="Cartesian force added per unit of residual action"),
        SHARED["command_scale"].replace(default=(500.0, 500.0), unit="N",
                                        meaning="Cartesian force per unit of direct action (and the "
                                        "scale of f_n_c, f_t_c in the observation)"),
        Param("position_scale", float, 0.1, "e_y's scale in the tracking term and the metrics",
              unit="m", gt=0),
        Param("force_scale", float, 0.1, "e_f's scale in the tracking term and the metrics", unit="N",
              gt=0),
        Param("effort_scale", float, 100.0, "the joint torques' scale in the effort term", unit="N m",
              gt=0),
        SHARED["effort_weight"].replace(default=0.01),
        Param("contact_penalty", float, 1000.0, "the contact term's rate while F_c = 0", unit="1/s", ge=0),
        Param("force_limit", float, 5.0, "F_c beyond it: the force_peak term and the force_limit cost",
              unit="N", gt=0),
        Param("force_penalty", float, 10.0, "the force_peak term's rate per unit of F_c / force_limit - 1",
              unit="1/s", ge=0),
        SHARED["sensor_noise_std"].replace(unit="rad", meaning="Gaussian noise on the link angles the "
                                           "controller measures (from the env's np_random)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        if round(kw.duration / kw.control_dt) < 1:
            raise ValueError(f"duration ({kw.duration} s) must last at least one control period "
                             f"(control_dt = {kw.control_dt} s)")
        if kw.pulse_start >= kw.duration:
            raise ValueError(f"pulse_start ({kw.pulse_start} s) must be before the end of the episode "
                             f"(duration = {kw.duration} s)")

    def _scenario_build(self, kw) -> ScenarioSetup:
        self.joint_model = kw.joint_model
        surface, backlash, (amp, start, length) = self._paper_case()
        self.arm = Hybrid2RArm(kw.joint_model, joints=JointParams(backlash, kw.restitution, kw.km, kw.bm),
                               surface=surface, sim=SimParams(physics_dt=kw.physics_dt))
        self.controller = hybrid_controller(kw.controller, kw.control_dt)
        self.pulse, self.pulse_amplitude = kw.pulse, amp
        self.pulse_start, self.pulse_length, self.duration = start, length, kw.duration
        self.position_scale, self.force_scale, self.effort_scale = (
            kw.position_scale, kw.force_scale, kw.effort_scale)
        self.contact_penalty, self.force_limit, self.force_penalty = (
            kw.contact_penalty, kw.force_limit, kw.force_penalty)
        self.q_op = self.arm.q_op.copy()
        self.xc_op = self.arm.constrained_position(self.q_op)
        command_scale = np.broadcast_to(kw.command_scale, (2,))
        return ScenarioSetup(
            model=self.arm.model, data=self.arm.data, n_steps=int(round(kw.duration / kw.control_dt)),
            residual_scale=kw.residual_scale, command_scale=kw.command_scale, command_limit=None,
            obs_scales={"0.01": 0.01, "0.1": 0.1, "10": 10.0, "1": 1.0, "1e-4": 1e-4, "preload": kw.preload,
                        "command_scale[0]": command_scale[0], "command_scale[1]": command_scale[1]},
        )

    def _paper_case(self) -> tuple[Surface, float, tuple[float, float, float]]:
        """The paper task's surface, clearance and pulse (amplitude, start, length), from the keywords:
        the model is built with them and every reset restores them before the conditions apply."""
        kw = self.keywords
        surface = Surface(theta=kw.surface_theta, mass=kw.surface_mass, damping=kw.surface_damping,
                          stiffness=kw.surface_stiffness, preload=kw.preload)
        amp = PAPER_PULSE_AMPLITUDE if kw.pulse_amplitude is None else kw.pulse_amplitude
        return surface, kw.backlash, (amp, kw.pulse_start, kw.pulse_length)

    @property
    def surface(self) -> Surface:
        """The surface of this episode (the paper's, or the benchmark's draw)."""
        return self.arm.surface

    # ---- references ------------------------------------------------------------------
    def pulse_on(self, t: float) -> bool:
        return self.pulse_start <= t + 1e-12 < self.pulse_start + self.pulse_length

    def reference(self, t: float) -> tuple[float, float]:
        """(y_cd, F_cd) at ``t``: the operating point and the preload plus the pulse."""
        on = self.pulse_on(t)
        dy = self.pulse_amplitude if on and self.pulse == "position" else 0.0
        df = self.pulse_amplitude if on and self.pulse == "force" else 0.0
        return float(self.xc_op[1] + dy), float(self.surface.preload + df)

    # ---- the benchmark task ------------------------------------------------------------
    def _scenario_sample_task(self, rng) -> dict:
        """The conditions of one benchmark episode (docs/hybrid_2r.md, "Benchmark task"): the
        surface's M, B, K over the paper's sweep (Figures 8-10) and where it really is, the
        pulse of the constructor's kind (sign, size, start, length) and, for backlash joints,
        the clearance."""
        lo, hi = BENCHMARK_PULSE[self.pulse]
        c = {
            "surface_stiffness": float(np.exp(rng.uniform(*np.log(BENCHMARK_RANGES["surface_stiffness"])))),
            "surface_damping": float(rng.uniform(*BENCHMARK_RANGES["surface_damping"])),
            "surface_mass": float(np.exp(rng.uniform(*np.log(BENCHMARK_RANGES["surface_mass"])))),
            "surface_offset": float(rng.uniform(*BENCHMARK_RANGES["surface_offset"])),
            "pulse_amplitude": float(rng.choice([-1.0, 1.0]) * rng.uniform(lo, hi)),
            "pulse_start": float(rng.uniform(*BENCHMARK_RANGES["pulse_start"])),
            "pulse_length": float(rng.uniform(*BENCHMARK_RANGES["pulse_length"])),
        }
        if self.joint_model == "backlash":
            c["backlash"] = float(rng.uniform(*BENCHMARK_RANGES["backlash"]))
        return c

    def _apply_conditions(self) -> None:
        """Restore the paper's case, then apply ``task_conditions`` (empty for the paper task)."""
        c = self.task_conditions
        surface, backlash, (amp, start, length) = self._paper_case()
        if c:
            surface = replace(surface, stiffness=c["surface_stiffness"], damping=c["surface_damping"],
                              mass=c["surface_mass"])
        self.arm.set_surface(surface, c.get("surface_offset", 0.0))
        if self.joint_model == "backlash":
            self.arm.set_backlash(c.get("backlash", backlash))
        self.pulse_amplitude = c.get("pulse_amplitude", amp)
        self.pulse_start = c.get("pulse_start", start)
        self.pulse_length = c.get("pulse_length", length)

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``contact_lost``: F_c = 0 (the tip off the surface, which hybrid control must not
        allow: the force loop has nothing to act on); ``force_limit``: F_c > ``force_limit``
        (5 N by default, the env's force-peak limit). Both from the contact force after the step."""
        fc = self.arm.contact_force()
        return {"contact_lost": float(fc <= 0.0), "force_limit": float(fc > self.force_limit)}

    # ---- scenario hooks -------------------------------------------------------------
    def _scenario_reset(self, options: dict) -> None:
        if self.task == "benchmark":  # the paper task never changes the model
            self._apply_conditions()
        q = self.q_op
        tau0 = self.arm.gravity(q) + self.arm.jacobian(q).T @ (self.surface.normal * self.surface.preload)
        self.arm.set_state(q, motor_offset=self.arm.static_offset(tau0))
        self.controller.reset()
        self.metrics = EpisodeMetrics(self.control_dt, ("y", "f"), ("tau_1", "tau_2"))
        #: (t, y_c - y_op, F_c) at each metrics sample of the episode (the step-response metrics)
        self.samples: list[tuple[float, float, float]] = []
        #: the errors [y_cd - y_c, F_cd - F_c] the controller saw at the latest sample (m, N; None
        #: before the first), and their backward difference (m/s, N/s; 0 on the first sample)
        self.measured_error: np.ndarray | None = None
        self.error_rate = np.zeros(2)

    def _measure(self) -> Measurement:
        q = self.arm.joint_angles()
        if self.sensor_noise_std > 0:
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, 2)
        return Measurement(q, self.arm.joint_velocities(), self.arm.constrained_position(q),
                           self.arm.contact_force())

    def _scenario_classical_command(self) -> np.ndarray:
        #: what the controller measured at this sample (its input; observed)
        self.measurement = m = self._measure()
        y_d, f_d = self.reference(self.time)
        e = np.array([y_d - m.constrained_position[1], f_d - m.contact_force])
        self.error_rate = (np.zeros(2) if self.measured_error is None
                           else (e - self.measured_error) / self.control_dt)
        self.measured_error = e
        e_y, e_f = e.tolist()
        f = self.controller.command([0.0, e_y], [e_f, 0.0], [f_d, 0.0])
        # f + J_c^-T G(q_k): the gravity compensation in the surface frame
        (j11, j12), (j21, j22) = self._command_jacobian().tolist()
        g1, g2 = gravity(self.arm.params, m.joint_angles.tolist()).tolist()
        return f + np.array(solve_2x2(j11, j21, j12, j22, g1, g2))

    def _command_jacobian(self) -> np.ndarray:
        """J_c(q_k) of eq. 4 at the latest measured link angles (those the command was computed from)."""
        p = self.arm.params
        return constrained_jacobian(self.measurement.joint_angles.tolist(), p.r1, p.r2, self.surface.theta)

    def _actuator_command(self, command: np.ndarray) -> np.ndarray:
        """The joint torques tau = J_c(q_k)^T f for the Cartesian command f (eq. 4)."""
        (j11, j12), (j21, j22) = self._command_jacobian().tolist()
        f1, f2 = command.tolist()
        return np.array([j11 * f1 + j21 * f2, j12 * f1 + j22 * f2])  # numpy's J.T @ f, term by term

    def _scenario_obs_values(self) -> dict[str, float]:
        # floats throughout (numpy's element-wise operations on 2-vectors, term by term: the same bits)
        m = self.measurement
        (q1, q2), (qd1, qd2), (xc, yc) = (m.joint_angles.tolist(), m.joint_velocities.tolist(),
                                          m.constrained_position.tolist())
        (e_y, e_f), (de_y, de_f) = self.measured_error.tolist(), self.error_rate.tolist()
        y_d, f_d = self.reference(self.time)
        (q1_op, q2_op), (xc_op, yc_op) = self.q_op.tolist(), self.xc_op.tolist()
        (m1, m2), (l1, l2) = self.arm.motor_angles().tolist(), self.arm.joint_angle_values()
        u1, u2 = self.classical_command.tolist()
        return {"e_y": e_y, "de_y": de_y, "e_f": e_f, "de_f": de_f, "y_c": yc - yc_op,
                "x_c": xc - xc_op, "f_c": m.contact_force, "q_1": q1 - q1_op, "q_2": q2 - q2_op, "dq_1": qd1,
                "dq_2": qd2, "gap_1": m1 - l1, "gap_2": m2 - l2, "f_n_c": u1, "f_t_c": u2,
                "y_ref": y_d - yc_op, "f_ref": f_d - self.surface.preload,
                "pulse_on": float(self.pulse_on(self.time)), "phase": self.time / self.duration}

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        y_d, f_d = self.reference(t)
        yc = self.arm.constrained_coordinates(*self.arm.joint_angle_values())[1]
        fc = self.arm.contact_force()
        self.metrics.add(t, (y_d - yc, f_d - fc), command)
        self.samples.append((t, yc - float(self.xc_op[1]), fc))

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        t = self.time
        y_d, f_d = self.reference(t)
        yc = self.arm.constrained_coordinates(*self.arm.joint_angle_values())[1]
        fc = self.arm.contact_force()
        dt = self.control_dt
        u1, u2 = (command / self.effort_scale).tolist()
        terms = {
            "tracking": -(((y_d - yc) / self.position_scale) ** 2
                          + ((f_d - fc) / self.force_scale) ** 2) * dt,
            "effort": -self.effort_weight * (u1 * u1 + u2 * u2) * dt,  # numpy's sum of squares
            "contact": -self.contact_penalty * dt if fc <= 0.0 else 0.0,
            "force_peak": (-self.force_penalty * (fc / self.force_limit - 1.0) * dt
                           if fc > self.force_limit else 0.0),
        }
        return terms

    def _scenario_info(self) -> dict:
        return {"contact_force": self.measurement.contact_force, "applied_force": self.applied_command.copy()}

    def _scenario_metrics(self) -> dict:
        out = self.metrics.summary()
        t, e, _ = self.metrics.arrays()
        dt = self.control_dt
        # Mixed units: the totals are in units of position_scale and force_scale.
        en = e / np.array([self.position_scale, self.force_scale])
        out.update(
            ise=float((en**2).sum() * dt), iae=float(np.abs(en).sum() * dt),
            e_max=float(np.abs(en).max()) if en.size else 0.0,
            e_mean=float(np.abs(en).sum(axis=1).mean()) if en.size else 0.0,
            ise_y=float((e[:, 0] ** 2).sum() * dt), ise_f=float((e[:, 1] ** 2).sum() * dt),
        )
        s = np.array(self.samples) if self.samples else np.zeros((0, 3))
        t_off = self.pulse_start + self.pulse_length
        fc = s[:, 2]
        out["contact_loss_time"] = float((fc <= 0.0).sum() * dt)
        out["force_max"] = float(fc.max()) if fc.size else 0.0
        pre = t < self.pulse_start
        y0 = float(s[pre, 1][-1]) if pre.any() else 0.0
        f0 = float(s[pre, 2][-1]) if pre.any() else self.surface.preload
        ry, rf = s[:, 1] - y0, fc - f0
        for loop, r in (("y", ry), ("f", rf)):
            amp = self.pulse_amplitude if (loop == "y") == (self.pulse == "position") else 0.0
            if amp != 0.0:
                for k, v in step_response_metrics(t, r, self.pulse_start, t_off, amp).items():
                    out[f"{loop}_{k}"] = v
            w = (t >= self.pulse_start) & (t < t_off)
            out[f"{loop}_dev_max"] = float(np.abs(r[w]).max()) if w.any() else 0.0
        key = "y" if self.pulse == "position" else "f"
        out["settling_time"] = out[f"{key}_settling_time"]
        out["settling_band"] = SETTLING_FRACTION * abs(self.pulse_amplitude)
        return out

    def _render_camera(self):
        return "overview"

