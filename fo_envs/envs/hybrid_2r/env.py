"""HybridForce2R-v0: the 2R arm in hybrid position/force control against a compliant surface."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.hybrid import (
    HYBRID_CONTROLLERS,
    constrained_jacobian,
    hybrid_controller,
)
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics, settling_time
from fo_envs.core.validation import check_choice, check_time_steps
from fo_envs.envs.hybrid_2r.model import (
    JOINT_MODELS,
    Hybrid2RArm,
    JointParams,
    SimParams,
    Surface,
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
# observation scales (each entry is divided by its scale)
_E_Y, _DE_Y, _E_F, _DE_F = 0.01, 0.1, 0.1, 10.0  # m, m/s, N, N/s
_DQ, _QD, _GAP = 0.1, 1.0, 1e-4  # rad, rad/s, rad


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


class HybridForce2REnv(ControlledEnv, EzPickle):
    """2R arm, hybrid position/force control: FO or PD/PI (Fonseca Ferreira & Machado 2003).

    The default episode is one of the paper's experiments: the arm at {x, y} = {1, 1}
    presses on the surface (theta = pi/2, a vertical wall; M, B, K = 1e-3, 1, 1e2) with
    the preload F_cd = 1 N, and a rectangular pulse of 0.1 m on the position reference
    y_cd (``pulse="position"``) or of 0.1 N on the force reference F_cd (``"force"``)
    starts at 0.1 s and lasts ``pulse_length``. Ts = 1 ms.

    ## Action space (Box(-1, 1, (2,)))

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0 | f_n: along x_c, into the surface | ``residual_scale[0] a_0`` (N) | ``command_scale[0] a_0`` (N) |
    | 1 | f_t: along y_c, along the surface | ``residual_scale[1] a_1`` (N) | ``command_scale[1] a_1`` (N) |

    The command is the Cartesian force the controller asks of the gripper, in the
    surface frame: the position loop's output (along y_c), the force loop's output plus
    the force reference (along x_c) and the gravity compensation J_c^-T G(q). The joint
    torques are tau = J_c(q_k)^T f, held over the control period.

    ## Observation space (Box(-inf, inf, (19,)), float32)

    | i | name | meaning | scale |
    |---|---|---|---|
    | 0 | e_y | y_cd - y_c | / 0.01 m |
    | 1 | de_y | its backward difference | / 0.1 m/s |
    | 2 | e_f | F_cd - F_c | / 0.1 N |
    | 3 | de_f | its backward difference | / 10 N/s |
    | 4 | y_c | y_c minus the operating point | / 0.1 m |
    | 5 | x_c | x_c minus the operating point (into the surface) | / 0.01 m |
    | 6 | f_c | contact force F_c | / preload |
    | 7-8 | q_1, q_2 | link angles minus the operating point | / 0.1 rad |
    | 9-10 | dq_1, dq_2 | link velocities | / 1 rad/s |
    | 11-12 | gap_1, gap_2 | motor minus link angle (0 for ideal joints) | / 1e-4 rad |
    | 13-14 | f_n_c, f_t_c | the classical command | / command_scale |
    | 15 | y_ref | y_cd minus the operating point | / 0.1 m |
    | 16 | f_ref | F_cd minus the preload | / 0.1 N |
    | 17 | pulse_on | 1 while the pulse is on | 1 |
    | 18 | phase | t / duration | 1 |

    ## Reward

    ``tracking = -((e_y / position_scale)^2 + (e_f / force_scale)^2) Ts`` (its sum is
    -ise in those units), ``effort = -effort_weight sum_i (tau_i / effort_scale)^2 Ts``,
    ``contact = -contact_penalty Ts`` while F_c = 0 (contact lost), ``force_peak =
    -force_penalty (F_c / force_limit - 1) Ts`` while F_c > force_limit.

    ## Arguments (the task; the others are in docs/hybrid_2r.md)

    * ``task``: ``"paper"`` (default, the episode above) or ``"benchmark"`` (conditions drawn
      at ``reset(seed=...)``, below).
    * ``action_delay``: control periods (1 ms each) between a command and its application (0).
    * ``sensor_noise_std``: Gaussian noise (rad) on the link angles the controller measures (0).

    ## Starting State

    At rest at the operating point {1, 1} m, pushing the surface with the preload (1 N).
    ``task="benchmark"`` draws, per episode (``BENCHMARK_RANGES``, ``BENCHMARK_PULSE``): the
    surface's K (10-200 N/m, log-uniform), B (0.5-2 N s/m), M (1e-4 to 1e-2 kg, log-uniform),
    its offset from where the controller expects it (+-2 mm along the normal: the start force is
    preload - K offset), the pulse of the ``pulse`` kind (sign, 1-4 mm or 0.05-0.3 N, start
    0.05-0.5 s, length 0.3-1.2 s) and, with ``joint_model="backlash"``, the clearance h
    (0.9e-4 to 3.6e-4 rad). The observation has the references and the measurements, never
    these parameters. Ranges suit the default 2 s ``duration``.

    ## Episode End

    Truncated at ``duration`` (2 s); terminated only if the simulation diverges. Losing contact
    does not end it. Each step's ``info["cost"]``: ``contact_lost`` (F_c = 0) plus
    ``force_limit`` (F_c > ``force_limit``); the episode's metrics sum them.

    ## Version History

    * v0: initial version. Before any release, the defaults residual_scale (20 -> 1000 N)
      and contact_penalty (10 -> 1000 per second) changed; classical episodes did not.
    * v0: task, action_delay and info['cost'] added (sensor_noise_std was there); the default
      (paper) episode is unchanged.
    """

    def __init__(
        self,
        controller: str = "fo",
        joint_model: str = "ideal",
        action_mode: str = "residual",
        pulse: str = "position",
        pulse_amplitude: float | None = None,
        pulse_start: float = 0.1,
        pulse_length: float = 1.0,
        duration: float = 2.0,
        surface_theta: float = np.pi / 2,
        surface_mass: float = 1e-3,
        surface_damping: float = 1.0,
        surface_stiffness: float = 1e2,
        preload: float = 1.0,
        backlash: float = 1.8e-4,
        restitution: float = 0.8,
        km: float = 2e6,
        bm: float = 1e4,
        control_dt: float = 1e-3,
        physics_dt: float = 5e-5,
        residual_scale=(1000.0, 1000.0),
        command_scale=(500.0, 500.0),
        position_scale: float = 0.1,
        force_scale: float = 0.1,
        effort_scale: float = 100.0,
        effort_weight: float = 0.01,
        contact_penalty: float = 1000.0,
        force_limit: float = 5.0,
        force_penalty: float = 10.0,
        sensor_noise_std: float = 0.0,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, controller, joint_model, action_mode, pulse, pulse_amplitude, pulse_start,
            pulse_length, duration, surface_theta, surface_mass, surface_damping,
            surface_stiffness, preload, backlash, restitution, km, bm, control_dt, physics_dt,
            residual_scale, command_scale, position_scale, force_scale, effort_scale,
            effort_weight, contact_penalty, force_limit, force_penalty, sensor_noise_std,
            render_mode, task, action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_choice("controller", controller, HYBRID_CONTROLLERS)
        check_choice("joint_model", joint_model, JOINT_MODELS)
        check_choice("pulse", pulse, PULSES)
        for name, v in (("pulse_start", pulse_start), ("effort_weight", effort_weight),
                        ("contact_penalty", contact_penalty), ("force_penalty", force_penalty),
                        ("sensor_noise_std", sensor_noise_std)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        for name, v in (("pulse_length", pulse_length), ("duration", duration),
                        ("position_scale", position_scale), ("force_scale", force_scale),
                        ("effort_scale", effort_scale), ("force_limit", force_limit)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if pulse_start >= duration:
            raise ValueError(f"pulse_start ({pulse_start} s) must be before the end ({duration} s)")
        amp = (0.1 if pulse_amplitude is None else float(pulse_amplitude))
        if not np.isfinite(amp):
            raise ValueError(f"pulse_amplitude must be finite, got {pulse_amplitude!r}")
        self.controller_name = controller
        self.joint_model = joint_model
        surface = Surface(theta=surface_theta, mass=surface_mass, damping=surface_damping,
                          stiffness=surface_stiffness, preload=preload)
        self.arm = Hybrid2RArm(joint_model, joints=JointParams(backlash, restitution, km, bm),
                               surface=surface, sim=SimParams(physics_dt=physics_dt))
        self.surface = self.arm.surface
        self.mj_model, self.mj_data = self.arm.model, self.arm.data
        self.controller = hybrid_controller(controller, control_dt)
        self.pulse, self.pulse_amplitude = pulse, amp
        self.pulse_start, self.pulse_length, self.duration = pulse_start, pulse_length, duration
        self.position_scale, self.force_scale = float(position_scale), float(force_scale)
        self.effort_scale, self.effort_weight = float(effort_scale), float(effort_weight)
        self.contact_penalty, self.force_limit = float(contact_penalty), float(force_limit)
        self.force_penalty, self.sensor_noise_std = float(force_penalty), float(sensor_noise_std)
        self.q_op = self.arm.q_op.copy()
        self.xc_op = self.arm.constrained_position(self.q_op)
        obs_names = ("e_y", "de_y", "e_f", "de_f", "y_c", "x_c", "f_c", "q_1", "q_2", "dq_1",
                     "dq_2", "gap_1", "gap_2", "f_n_c", "f_t_c", "y_ref", "f_ref", "pulse_on",
                     "phase")
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt,
            n_steps=int(round(duration / control_dt)), action_mode=action_mode,
            command_names=("f_n", "f_t"), residual_scale=residual_scale,
            command_scale=command_scale, command_limit=None, obs_names=obs_names,
            render_mode=render_mode, task=task, action_delay=action_delay,
        )
        # the paper's case, restored by every reset before the episode's conditions apply
        self._nominal = {"surface": self.surface, "backlash": self.arm.joints.backlash,
                         "pulse": (self.pulse_amplitude, self.pulse_start, self.pulse_length)}
        self._obs_scale = np.array([
            _E_Y, _DE_Y, _E_F, _DE_F, 0.1, 0.01, preload, _DQ, _DQ, _QD, _QD, _GAP, _GAP,
            *self.command_scale, 0.1, 0.1, 1.0, 1.0])
        self._reset_buffers()

    def _reset_buffers(self) -> None:
        self.metrics = EpisodeMetrics(self.control_dt, ("y", "f"), ("tau_1", "tau_2"))
        self._samples: list[tuple[float, float, float]] = []  # t, y_c - y_op, F_c
        self._e = np.zeros(2)
        self._de = np.zeros(2)
        self._meas = (self.q_op.copy(), np.zeros(2), self.xc_op.copy(), self.surface.preload)
        self._first = True
        self._jc = np.eye(2)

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
        surface = self._nominal["surface"]
        if c:
            surface = replace(surface, stiffness=c["surface_stiffness"], damping=c["surface_damping"],
                              mass=c["surface_mass"])
        self.arm.set_surface(surface, c.get("surface_offset", 0.0))
        self.surface = self.arm.surface
        if self.joint_model == "backlash":
            self.arm.set_backlash(c.get("backlash", self._nominal["backlash"]))
        amp, start, length = self._nominal["pulse"]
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
        self._reset_buffers()
        self._first = True

    def _measure(self):
        q = self.arm.joint_angles()
        if self.sensor_noise_std > 0:
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, 2)
        return q, self.arm.joint_velocities(), self.arm.constrained_position(q), self.arm.contact_force()

    def _scenario_classical_command(self) -> np.ndarray:
        q, qd, xc, fc = self._meas = self._measure()
        y_d, f_d = self.reference(self.time)
        e = np.array([y_d - xc[1], f_d - fc])
        self._de = np.zeros(2) if self._first else (e - self._e) / self.control_dt
        self._e, self._first = e, False
        p = self.arm.params
        jc = constrained_jacobian(q, p.r1, p.r2, self.surface.theta)
        f = self.controller.command(np.array([0.0, e[0]]), np.array([e[1], 0.0]),
                                    np.array([f_d, 0.0]))
        self._jc = jc
        return f + np.linalg.solve(jc.T, self.arm.gravity(q))

    def _actuator_command(self, command: np.ndarray) -> np.ndarray:
        """The joint torques tau = J_c(q_k)^T f for the Cartesian command f (eq. 4)."""
        return self._jc.T @ command

    def _scenario_observation(self) -> np.ndarray:
        q, qd, xc, fc = self._meas
        y_d, f_d = self.reference(self.time)
        gap = self.arm.motor_angles() - self.arm.joint_angles()
        raw = np.concatenate([
            [self._e[0], self._de[0], self._e[1], self._de[1], xc[1] - self.xc_op[1],
             xc[0] - self.xc_op[0], fc], q - self.q_op, qd, gap, self.classical_command,
            [y_d - self.xc_op[1], f_d - self.surface.preload, float(self.pulse_on(self.time)),
             self.time / self.duration],
        ])
        return (raw / self._obs_scale).astype(np.float32)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        y_d, f_d = self.reference(t)
        yc = self.arm.constrained_position(self.arm.joint_angles())[1]
        fc = self.arm.contact_force()
        self.metrics.add(t, (y_d - yc, f_d - fc), command)
        self._samples.append((t, yc - self.xc_op[1], fc))

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        t = self.time
        y_d, f_d = self.reference(t)
        yc = self.arm.constrained_position(self.arm.joint_angles())[1]
        fc = self.arm.contact_force()
        dt = self.control_dt
        terms = {
            "tracking": -(((y_d - yc) / self.position_scale) ** 2
                          + ((f_d - fc) / self.force_scale) ** 2) * dt,
            "effort": -self.effort_weight * float(np.sum((command / self.effort_scale) ** 2)) * dt,
            "contact": -self.contact_penalty * dt if fc <= 0.0 else 0.0,
            "force_peak": (-self.force_penalty * (fc / self.force_limit - 1.0) * dt
                           if fc > self.force_limit else 0.0),
        }
        return terms

    def _scenario_info(self) -> dict:
        return {"contact_force": self._meas[3], "applied_force": self.applied_command.copy()}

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
        s = np.array(self._samples) if self._samples else np.zeros((0, 3))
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

