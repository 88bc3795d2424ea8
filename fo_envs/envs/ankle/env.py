"""CableAnkleRehab-v0: CABLEankle moving the foot through a flexion exercise under cable-length PID."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from gymnasium.utils import EzPickle

from fo_envs.controllers.cable_pid import PAPER_GAINS, AdmittanceReference, CableLengthPID
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.trajectories import trapezoidal_velocity_profile
from fo_envs.core.validation import check_choice, check_positive, check_time_steps
from fo_envs.envs.ankle.model import (
    GEOMETRIES,
    ROM_DEG,
    AnkleGeometry,
    CableAnkle,
    DeviceParams,
    passive_moment,
    rate_matrix,
    rotation,
)

CONTROLLERS = ("pid",)
MODES = ("passive", "resistive", "cooperative")
#: Section 5: the resistive case's external moment, 0.5 N m about y
PAPER_RESISTIVE_MOMENT = 0.5
SETTLING_BAND = np.radians(0.5)  # rad
_DEG = np.pi / 180.0
ROM_RAD = np.radians([ROM_DEG["phi"], ROM_DEG["theta"], ROM_DEG["alpha"]])  # rows: phi, theta, alpha

# ``task="benchmark"``: the patients and exercises a deployed device meets (docs/ankle.md, "Benchmark task")
#: exercise end angle phi (deg), uniform: plantarflexion within Table 1's 50 deg, with a margin
BENCHMARK_AMPLITUDE_DEG = (-45.0, -15.0)
#: move time (s), uniform: slow, smooth motion (Section 3.3), 1.3-9 deg/s on average
BENCHMARK_T_MOVE = (5.0, 12.0)
#: the patient's foot mass (kg), uniform around Section 5's 1 kg; the device plans with 1 kg
BENCHMARK_FOOT_MASS = (0.8, 1.3)
#: the ankle's passive stiffness beyond ``ankle_stiffness`` (N m/rad, which the device plans with), uniform
BENCHMARK_STIFFNESS = (0.0, 0.1)
#: passive mode: the muscles' residual tone about y (N m), uniform
BENCHMARK_TONE = (-0.2, 0.2)
#: resistive mode: the patient's push as a share of the prescribed resistance, uniform
BENCHMARK_PUSH_SHARE = (0.6, 1.4)
#: cooperative mode: the patient's intent gain (N m/rad), uniform
BENCHMARK_INTENT_GAIN = (2.5, 10.0)
#: a tremor about y: amplitude (N m) and frequency (Hz), uniform
BENCHMARK_TREMOR = (0.0, 0.05)
BENCHMARK_TREMOR_HZ = (4.0, 8.0)


@dataclass(frozen=True)
class FlexionExercise:
    """phi from 0 to ``amplitude_deg`` in ``t_move`` (trapezoidal velocity, accelerating over
    ``alpha t_move``), then held ``t_hold``. Default: the paper's 0 to -40 deg (Section 5; the
    move time is not in the paper). Returns ((phi, theta, alpha), their rates) in rad, rad/s."""

    amplitude_deg: float = -40.0
    t_move: float = 8.0
    t_hold: float = 2.0
    alpha: float = 0.25

    def __post_init__(self):
        if not np.isfinite(self.amplitude_deg):
            raise ValueError(f"amplitude_deg must be finite (deg), got {self.amplitude_deg!r}")
        check_positive("t_move", self.t_move, "s")
        check_positive("t_hold", self.t_hold, "s")
        if not 0.0 <= self.alpha <= 0.5:
            raise ValueError(f"alpha must be in [0, 0.5] (share of t_move accelerating), got {self.alpha!r}")

    @property
    def duration(self) -> float:
        return self.t_move + self.t_hold

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        s, v, _ = trapezoidal_velocity_profile(np.radians(self.amplitude_deg), self.t_move, self.alpha, t)
        return np.array([s, 0.0, 0.0]), np.array([v, 0.0, 0.0])


@dataclass(frozen=True)
class Patient:
    """The patient's muscles: a moment on the foot (N m, frame A).

    ``moment``: a constant 3-vector (the resistive case: (0, 0.5, 0)). ``intent_gain`` (N m/rad):
    a patient who tries to follow the exercise, M_y = intent_gain (phi_ex - phi), clipped to
    ``intent_max`` (the cooperative case). ``tremor_amplitude`` (N m) at ``tremor_hz`` about y,
    and a spasm of ``spasm_moment`` (N m about y) from ``spasm_time`` for ``spasm_duration`` s,
    are optional disturbances."""

    moment: tuple = (0.0, 0.0, 0.0)
    intent_gain: float = 0.0
    intent_max: float = 0.5
    tremor_amplitude: float = 0.0
    tremor_hz: float = 5.0
    spasm_time: float | None = None
    spasm_moment: float = 0.0
    spasm_duration: float = 0.3

    def __call__(self, t: float, phi: float, phi_exercise: float) -> np.ndarray:
        m = np.array(self.moment, dtype=float)
        if self.intent_gain:
            m[1] += np.clip(self.intent_gain * (phi_exercise - phi), -self.intent_max, self.intent_max)
        if self.tremor_amplitude:
            m[1] += self.tremor_amplitude * np.sin(2 * np.pi * self.tremor_hz * t)
        if self.spasm_time is not None and self.spasm_time <= t < self.spasm_time + self.spasm_duration:
            m[1] += self.spasm_moment
        return m


def default_patient(mode: str) -> Patient:
    """Passive: relaxed (no moment). Resistive: the paper's 0.5 N m about y, against the device's
    motion to phi < 0. Cooperative: a patient who pulls toward the exercise (5 N m/rad, <= 0.5 N m)."""
    if mode == "resistive":
        return Patient(moment=(0.0, PAPER_RESISTIVE_MOMENT, 0.0))
    if mode == "cooperative":
        return Patient(intent_gain=5.0)
    return Patient()


class CableAnkleRehabEnv(ControlledEnv, EzPickle):
    """CABLEankle (S-4SPS, four cables) moving the foot about the ankle (Venkata Sai Prathyush et al. 2022).

    The default episode is the paper's exercise: phi from 0 to -40 deg (plantarflexion) in
    8 s, held 2 s, in passive mode, Table 2's geometry with the foot points' lost minus signs
    restored (``geometry="printed"`` for the table as printed), the cable-length PID of eq. (8)
    with Table 2's gains and the cable-velocity feed-forward of Figure 6, at 100 Hz.

    Modes: ``"passive"`` (relaxed foot, the device does all the work), ``"resistive"`` (the
    patient pushes 0.5 N m about y against the device's motion, which the device resists by
    holding the exercise), ``"cooperative"`` (the device reads the patient's moment from the
    cable tensions, eq. 6, and moves its reference with an admittance in that direction).

    ## Action space (Box(-1, 1, (4,)))

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0-3 | cable i+1 velocity (m/s, + pays out) | ``residual_scale a_i`` | ``command_scale a_i`` |

    Commands are clipped to +/- ``command_limit`` (the motor speed limit times the pulley radius).

    ## Observation space (Box(-inf, inf, (27,)), float32)

    | i | name | meaning | scale |
    |---|---|---|---|
    | 0-2 | e_phi, e_theta, e_alpha | reference minus measured angle | / 1 deg |
    | 3-5 | phi, theta, alpha | measured angles | / 0.5 rad |
    | 6-8 | dphi, dtheta, dalpha | angle rates | / 0.5 rad/s |
    | 9-12 | e_l1..e_l4 | desired minus measured cable length | / 1 mm |
    | 13-16 | T_1..T_4 | cable tensions | / tension_limit |
    | 17-20 | u_c1..u_c4 | the classical command | / command_scale |
    | 21 | ankle_load | model-based |F_R| from the measured tensions (eq. 5) | / ankle_load_limit |
    | 22-24 | m_phi, m_theta, m_alpha | patient moment sensed through the tensions (eq. 6) | / 0.5 N m |
    | 25 | ref_phi | reference phi | / 0.5 rad |
    | 26 | phase | t / duration | 1 |

    ## Reward

    ``tracking = -|e_angles / 1 deg|^2 dt``; ``resistance = -((m_phi - M_res) / 0.5 N m)^2 dt`` in
    resistive mode (deliver the prescribed resistance M_res); ``effort = -effort_weight sum
    (tau_i / 0.5 N m)^2 dt`` (motor torques); ``ankle_load = -limit_penalty (|F_R| / limit - 1) dt``
    and ``tension = -limit_penalty (T_max / limit - 1) dt`` while over their limits;
    ``rom = -rom_penalty`` once, when an angle leaves the range of motion (the episode then
    terminates if ``terminate_on_rom``).

    ## Starting State

    The foot at rest at the exercise's start (phi = 0), the winches set to hold it with the
    planned tensions. ``task="paper"`` (default): the keywords' exercise and patient (the paper's
    0 to -40 deg in 8 s). ``task="benchmark"`` draws at ``reset(seed=...)`` (``info["conditions"]``,
    docs/ankle.md): the end angle phi uniform in [-45, -15] deg, the move time in [5, 12] s (then
    held ``t_hold``), and the patient: foot mass in [0.8, 1.3] kg, passive ankle stiffness
    [0, 0.1] N m/rad above ``ankle_stiffness``, a tremor of [0, 0.05] N m at [4, 8] Hz about y
    and, by mode, a muscle tone of [-0.2, 0.2] N m (passive), a push of 0.6-1.4 times the
    prescribed resistance (resistive) or an intent gain of [2.5, 10] N m/rad (cooperative); a
    ``patient`` given by keyword is kept instead of these moments (the PettingZoo patient agent
    is the muscles). The device keeps planning with its model (1 kg foot, ``ankle_stiffness``,
    the prescribed resistance); the observation holds the reference and the measurements, not
    these parameters. The episode then lasts t_move + t_hold.

    ## Episode End

    Truncated at the exercise's end (t_move + t_hold); terminated when an angle leaves the range
    of motion (``terminate_on_rom``) or the simulation diverges.

    ## Arguments (beyond the ones above, docs/ankle.md)

    ``task`` ("paper", "benchmark"), ``action_delay`` (control periods, 0), ``sensor_noise_std``
    (m, 0: Gaussian noise on the measured cable lengths).

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    Per step, each 0 or 1: ``ankle_load`` (|F_R| > ``ankle_load_limit``), ``tension_limit``
    (a tension > ``tension_limit``, 90 N), ``slack`` (a cable at zero tension), ``rom`` (an angle
    outside the range of motion).

    ## Version History

    * v0: initial version; task, action_delay and info['cost'] added (sensor_noise_std was
      there); the default (paper) episode is unchanged.
    """

    def __init__(
        self,
        controller: str = "pid",
        mode: str = "passive",
        geometry: str = "corrected",
        action_mode: str = "residual",
        exercise: Callable | None = None,
        patient: Patient | Callable | None = None,
        ankle_stiffness: float = 0.0,
        ankle_damping: float = 0.05,
        kp: float = PAPER_GAINS[0],
        ki: float = PAPER_GAINS[1],
        kd: float = PAPER_GAINS[2],
        tension_floor: float = 2.0,
        admittance_damping: float = 2.0,
        feedforward: bool = True,
        ankle_load_limit: float = 30.0,
        tension_limit: float = 90.0,
        rom_deg: dict | None = None,
        terminate_on_rom: bool = True,
        control_dt: float = 0.01,
        physics_dt: float = 5e-4,
        residual_scale=0.005,
        command_scale=0.05,
        command_limit=0.1,
        effort_weight: float = 0.01,
        limit_penalty: float = 10.0,
        rom_penalty: float = 100.0,
        sensor_noise_std: float = 0.0,
        render_mode: str | None = None,
        task: str = "paper",
        action_delay: int = 0,
    ):
        EzPickle.__init__(
            self, controller=controller, mode=mode, geometry=geometry, action_mode=action_mode,
            exercise=exercise, patient=patient, ankle_stiffness=ankle_stiffness,
            ankle_damping=ankle_damping, kp=kp, ki=ki, kd=kd, tension_floor=tension_floor,
            admittance_damping=admittance_damping, feedforward=feedforward, ankle_load_limit=ankle_load_limit,
            tension_limit=tension_limit, rom_deg=rom_deg, terminate_on_rom=terminate_on_rom,
            control_dt=control_dt, physics_dt=physics_dt, residual_scale=residual_scale,
            command_scale=command_scale, command_limit=command_limit, effort_weight=effort_weight,
            limit_penalty=limit_penalty, rom_penalty=rom_penalty, sensor_noise_std=sensor_noise_std,
            render_mode=render_mode, task=task, action_delay=action_delay,
        )
        # first: the model and the controller divide by the time steps
        check_time_steps(control_dt, physics_dt)
        check_choice("controller", controller, CONTROLLERS)
        check_choice("mode", mode, MODES)
        check_choice("geometry", geometry, GEOMETRIES)
        for name, v in (("ankle_stiffness", ankle_stiffness), ("ankle_damping", ankle_damping),
                        ("tension_floor", tension_floor), ("effort_weight", effort_weight),
                        ("limit_penalty", limit_penalty), ("rom_penalty", rom_penalty),
                        ("sensor_noise_std", sensor_noise_std)):
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        for name, v in (("ankle_load_limit", ankle_load_limit), ("tension_limit", tension_limit)):
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        rom = dict(ROM_DEG if rom_deg is None else rom_deg)
        if set(rom) != set(ROM_DEG):
            raise ValueError(f"rom_deg must have the keys {sorted(ROM_DEG)}, got {sorted(rom)}")
        for k, (lo, hi) in rom.items():
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < 0 < hi):
                raise ValueError(f"rom_deg[{k!r}] must be (lower < 0 < upper) in deg, got {(lo, hi)!r}")
        if task == "benchmark" and exercise is not None and not isinstance(exercise, FlexionExercise):
            raise ValueError("task='benchmark' draws the flexion exercise's amplitude and move time: "
                             f"exercise must be None or a FlexionExercise, got {type(exercise).__name__}")
        self.controller_name = controller
        self.mode = mode
        self.geometry_name = geometry
        self.exercise = exercise if exercise is not None else FlexionExercise()
        self.duration = check_positive("exercise duration", getattr(self.exercise, "duration", 10.0), "s")
        self.patient = patient if patient is not None else default_patient(mode)
        # the keywords' case, restored on every reset (the benchmark task replaces it per episode)
        self._exercise_default, self._patient_default = self.exercise, self.patient
        self._patient_given = patient is not None  # then the benchmark keeps it (e.g. the PettingZoo muscles)
        self._duration_default = self.duration
        self.rom = np.radians([rom["phi"], rom["theta"], rom["alpha"]])  # (3, 2): rows phi, theta, alpha
        self.device = DeviceParams(ankle_stiffness=ankle_stiffness, ankle_damping=ankle_damping,
                                   physics_dt=physics_dt)
        self.ankle = CableAnkle(AnkleGeometry.named(geometry), self.device)
        self.geometry = self.ankle.geometry
        self.mj_model, self.mj_data = self.ankle.model, self.ankle.data
        self.pid = CableLengthPID(control_dt, kp=kp, ki=ki, kd=kd)
        self.admittance = AdmittanceReference(control_dt, damping=admittance_damping,
                                              lower=tuple(self.rom[:, 0]), upper=tuple(self.rom[:, 1]))
        self.tension_floor = float(tension_floor)
        self.feedforward = bool(feedforward)
        self.ankle_load_limit, self.tension_limit = float(ankle_load_limit), float(tension_limit)
        self.terminate_on_rom = bool(terminate_on_rom)
        self.effort_weight, self.limit_penalty = float(effort_weight), float(limit_penalty)
        self.rom_penalty, self.sensor_noise_std = float(rom_penalty), float(sensor_noise_std)
        #: the moment the device plans its tensions for: the prescribed resistance in resistive mode
        self.resistance_moment = (np.array(getattr(self.patient, "moment", np.zeros(3)), float)
                                  if mode == "resistive" else np.zeros(3))
        obs_names = ("e_phi", "e_theta", "e_alpha", "phi", "theta", "alpha", "dphi", "dtheta",
                     "dalpha", "e_l1", "e_l2", "e_l3", "e_l4", "T_1", "T_2", "T_3", "T_4", "u_c1",
                     "u_c2", "u_c3", "u_c4", "ankle_load", "m_phi", "m_theta", "m_alpha", "ref_phi",
                     "phase")
        self.extra_patient_moment = np.zeros(3)
        self._setup(
            control_dt=control_dt, physics_dt=physics_dt, n_steps=int(round(self.duration / control_dt)),
            action_mode=action_mode, command_names=("ldot_1", "ldot_2", "ldot_3", "ldot_4"),
            residual_scale=residual_scale, command_scale=command_scale, command_limit=command_limit,
            obs_names=obs_names, render_mode=render_mode, task=task, action_delay=action_delay,
        )
        self._n_steps_default = self.n_steps
        m = self.mj_model
        self._ankle_joint = m.joint("ankle").id
        foot = self.ankle.foot_body
        self._plant_default = (float(m.body_mass[foot]), m.body_inertia[foot].copy(),
                               float(m.jnt_stiffness[self._ankle_joint]))
        self._obs_scale = np.concatenate([
            np.full(3, _DEG), np.full(3, 0.5), np.full(3, 0.5), np.full(4, 1e-3),
            np.full(4, self.tension_limit), self.command_scale, [self.ankle_load_limit],
            np.full(3, 0.5), [0.5, 1.0]])
        self._reset_buffers()

    # ---- references and the patient ------------------------------------------------------------
    def _reset_buffers(self) -> None:
        self.metrics = EpisodeMetrics(self.control_dt, ("phi", "theta", "alpha"),
                                      ("tau_1", "tau_2", "tau_3", "tau_4"))
        self._samples: list[np.ndarray] = []
        self._q_ref = np.zeros(3)
        self._q_ref_dot = np.zeros(3)
        self._l_des = np.zeros(4)
        self._t_plan_prev: np.ndarray | None = None
        self._meas = {"angles": np.zeros(3), "rates": np.zeros(3), "lengths": np.zeros(4),
                      "tensions": np.zeros(4), "load": 0.0, "m_sensed_a": np.zeros(3),
                      "m_sensed": np.zeros(3)}
        self._rom_hit = False
        self._m_plan = np.zeros(3)

    def exercise_reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        q, qd = self.exercise(t)
        return np.asarray(q, float), np.asarray(qd, float)

    def patient_moment(self, t: float) -> np.ndarray:
        """The patient's moment (N m, frame A): the ``patient`` profile plus
        ``extra_patient_moment`` (set by an outside agent, e.g. the PettingZoo patient)."""
        phi = self.ankle.angles()[0]
        return self.patient(t, phi, self.exercise_reference(t)[0][0]) + self.extra_patient_moment

    def planned_statics(self, q: np.ndarray, patient_moment) -> dict:
        """Eq. (7) at pose q for the weight, the passive stiffness and ``patient_moment``."""
        f, m = self.ankle.external_wrench(q, patient_moment)
        return self.geometry.statics(rotation(*q), f, m, self.tension_floor)

    def sensed_moment_frame_a(self, q, tensions) -> np.ndarray:
        """Eq. (6) with M_R = 0: M_ext = Q^T T; minus the model's weight and stiffness moments
        it is the patient's moment (N m, frame A)."""
        _, qt = self.geometry.structure_matrices(rotation(*q))
        _, m_model = self.ankle.external_wrench(q, np.zeros(3))
        return qt @ tensions - m_model

    def sensed_patient_moment(self, q, tensions) -> np.ndarray:
        """The sensed patient moment on the (phi, theta, alpha) axes (generalized moments, N m)."""
        return rate_matrix(q).T @ self.sensed_moment_frame_a(q, tensions)

    # ---- scenario hooks --------------------------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        """The benchmark's conditions (docs/ankle.md): the exercise (end angle, move time) and the
        patient (foot mass, passive stiffness and, unless a ``patient`` was given, the mode's moment
        profile and a tremor)."""
        c = {"amplitude_deg": float(rng.uniform(*BENCHMARK_AMPLITUDE_DEG)),
             "t_move": float(rng.uniform(*BENCHMARK_T_MOVE)),
             "foot_mass": float(rng.uniform(*BENCHMARK_FOOT_MASS)),
             "ankle_stiffness": float(rng.uniform(*BENCHMARK_STIFFNESS))}
        if self._patient_given:
            return c
        c["tremor_amplitude"] = float(rng.uniform(*BENCHMARK_TREMOR))
        c["tremor_hz"] = float(rng.uniform(*BENCHMARK_TREMOR_HZ))
        if self.mode == "passive":
            c["tone"] = float(rng.uniform(*BENCHMARK_TONE))
        elif self.mode == "resistive":
            c["push_share"] = float(rng.uniform(*BENCHMARK_PUSH_SHARE))
        else:
            c["intent_gain"] = float(rng.uniform(*BENCHMARK_INTENT_GAIN))
        return c

    def _apply_task(self) -> tuple[float, float]:
        """Set this episode's exercise, patient and plant (foot mass, ankle stiffness) from
        ``task_conditions``, or the keywords' case when there are none; returns (mass, stiffness)."""
        c = self.task_conditions
        mass0, inertia0, k0 = self._plant_default
        # the drawn stiffness is the patient's beyond the device's model of it (``ankle_stiffness``)
        mass, k = (c["foot_mass"], k0 + c["ankle_stiffness"]) if c else (mass0, k0)
        m = self.mj_model
        m.body_mass[self.ankle.foot_body] = mass
        m.body_inertia[self.ankle.foot_body] = inertia0 * (mass / mass0)
        m.jnt_stiffness[self._ankle_joint] = k
        if not c:
            self.exercise, self.patient = self._exercise_default, self._patient_default
            self.duration, self.n_steps = self._duration_default, self._n_steps_default
            return mass, k
        ex = self._exercise_default
        self.exercise = FlexionExercise(c["amplitude_deg"], c["t_move"], ex.t_hold, ex.alpha)
        self.duration = self.exercise.duration
        self.n_steps = int(round(self.duration / self.control_dt))
        if self._patient_given:
            self.patient = self._patient_default
            return mass, k
        tremor = dict(tremor_amplitude=c["tremor_amplitude"], tremor_hz=c["tremor_hz"])
        if self.mode == "passive":
            self.patient = Patient(moment=(0.0, c["tone"], 0.0), **tremor)
        elif self.mode == "resistive":  # the patient pushes more or less than the prescribed resistance
            self.patient = Patient(moment=tuple(c["push_share"] * self.resistance_moment), **tremor)
        else:
            self.patient = Patient(intent_gain=c["intent_gain"], **tremor)
        return mass, k

    def _scenario_reset(self, options: dict) -> None:
        mass, stiffness = self._apply_task()
        self._reset_buffers()
        self.pid.reset()
        q0, _ = self.exercise_reference(0.0)
        self.admittance.reset(q0)
        m0 = self.patient(0.0, q0[0], q0[0]) + self.extra_patient_moment
        m_start = m0 if self.mode != "cooperative" else np.zeros(3)
        if self.task_conditions:  # start at rest in the true plant: its foot mass and stiffness
            geom = replace(self.geometry, foot_mass=mass)
            r = rotation(*q0)
            f, m_w = geom.gravity_wrench(r)
            plan = geom.statics(r, f, m_w + m_start + passive_moment(r, stiffness), self.tension_floor)
        else:
            plan = self.planned_statics(q0, m_start)
        self.ankle.set_pose(q0, self.ankle.winch_lengths_for(q0, plan["tensions"]))
        self.ankle.set_patient_moment(m0)

    def _measure(self) -> dict:
        q = self.ankle.angles()
        lengths = self.ankle.cable_lengths()
        if self.sensor_noise_std > 0:
            lengths = lengths + self.np_random.normal(0.0, self.sensor_noise_std, 4)
        tensions = self.ankle.tensions()
        # eqs. (5)-(6) once: the model-based ankle load and the sensed patient moment (frame A
        # and on the angle axes), as ``sensed_moment_frame_a`` / ``sensed_patient_moment``
        pt, qt = self.geometry.structure_matrices(rotation(*q))
        f_w, m_model = self.ankle.external_wrench(q, np.zeros(3))
        m_a = qt @ tensions - m_model
        e = rate_matrix(q)
        return {"angles": q, "rates": np.linalg.solve(e, self.ankle.angular_velocity()), "lengths": lengths,
                "tensions": tensions, "load": float(np.linalg.norm(pt @ tensions - f_w)),
                "m_sensed_a": m_a, "m_sensed": e.T @ m_a}

    def _scenario_classical_command(self) -> np.ndarray:
        t, dt = self.time, self.control_dt
        self._meas = meas = self._measure()
        if self.mode == "cooperative":  # Section 4: the patient's moment is an intention to move
            q_ref, q_ref_dot = self.admittance.update(meas["m_sensed"])
            q_next = q_ref + q_ref_dot * dt
            # plan the tensions for the sensed moment, low-passed (0.05 s) so that the plan does not
            # feed back on the tensions it is sensed from
            w = dt / (0.05 + dt)
            self._m_plan = (1 - w) * self._m_plan + w * meas["m_sensed_a"]
            m_plan = self._m_plan
        else:
            q_ref, q_ref_dot = self.exercise_reference(t)
            q_next = self.exercise_reference(t + dt)[0]
            m_plan = self.resistance_moment
        self._q_ref, self._q_ref_dot = q_ref, q_ref_dot
        # Figure 6: inverse kinematics (eq. 2) gives the desired lengths; the cable-velocity block
        # is taken over the control period, (l(q_ref(t + dt)) - l(q_ref(t))) / dt, which the
        # zero-order hold integrates exactly (the instantaneous dl/dt = Q omega leaves a drift
        # that, at 1e5 N/m of cable stiffness, is 1 N of internal tension per 10 um).
        l_des = self.geometry.cable_lengths(rotation(*q_ref))
        l_next = self.geometry.cable_lengths(rotation(*q_next))
        # the winches also pay out the change of the planned cable stretch T/k (eq. 7's tensions)
        if self._t_plan_prev is None:
            self._t_plan_prev = self.planned_statics(q_ref, m_plan)["tensions"]
        t_next = self.planned_statics(q_next, m_plan)["tensions"]
        stretch = (t_next - self._t_plan_prev) / self.device.cable_stiffness
        self._t_plan_prev = t_next
        self._l_des = l_des
        if not self.feedforward:  # eq. (8) alone: the PID's output is the whole cable velocity
            return self.pid.command(l_des, meas["lengths"])
        return self.pid.command(l_des, meas["lengths"], (l_next - l_des - stretch) / dt)

    def _step_patient(self) -> None:
        self.ankle.set_patient_moment(self.patient_moment(self.time))

    def step(self, action):
        self._require_reset()
        self._step_patient()  # the patient's moment at t_k, held over the control period
        return super().step(action)

    def _scenario_observation(self) -> np.ndarray:
        meas = self._meas
        raw = np.concatenate([
            self._q_ref - meas["angles"], meas["angles"], meas["rates"], self._l_des - meas["lengths"],
            meas["tensions"], self.classical_command, [meas["load"]], meas["m_sensed"],
            [self._q_ref[0], self.time / self.duration]])
        return (raw / self._obs_scale).astype(np.float32)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        a = self.ankle
        q = a.angles()
        tensions = a.tensions()
        load = float(np.linalg.norm(a.ankle_reaction()))
        m_pat = a.data.xfrc_applied[a.foot_body, 3:].copy()
        ideal = self.planned_statics(self._q_ref, m_pat)
        self.metrics.add(t, self._q_ref - q, a.motor_torques(tensions))
        self._samples.append(np.concatenate([
            [t], q, self._q_ref, tensions, ideal["tensions"], [load, ideal["ankle_load"]],
            a.cable_lengths(), self._l_des, m_pat, command]))

    def _over_limits(self) -> tuple[float, float]:
        load = float(np.linalg.norm(self.ankle.ankle_reaction()))
        return load, float(self.ankle.tensions().max())

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        dt = self.control_dt
        q = self.ankle.angles()
        e = (self._q_ref - q) / _DEG
        load, tmax = self._over_limits()
        tau = self.ankle.motor_torques()
        terms = {
            "tracking": -float(e @ e) * dt,
            "effort": -self.effort_weight * float(np.sum((tau / 0.5) ** 2)) * dt,
            "ankle_load": (-self.limit_penalty * (load / self.ankle_load_limit - 1.0) * dt
                           if load > self.ankle_load_limit else 0.0),
            "tension": (-self.limit_penalty * (tmax / self.tension_limit - 1.0) * dt
                        if tmax > self.tension_limit else 0.0),
        }
        if self.mode == "resistive":
            m_sensed = self._meas["m_sensed"][0]  # measured at this instant by the classical command
            terms["resistance"] = -((m_sensed - self.resistance_moment[1]) / 0.5) ** 2 * dt
        out_of_rom = bool(np.any(q < self.rom[:, 0]) or np.any(q > self.rom[:, 1]))
        terms["rom"] = -self.rom_penalty if out_of_rom and not self._rom_hit else 0.0
        self._rom_hit = self._rom_hit or out_of_rom
        return terms

    def _scenario_terminated(self) -> bool:
        return self.terminate_on_rom and self._rom_hit

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """Per step, 1 if violated: ``ankle_load`` (|F_R| over ``ankle_load_limit``, 30 N by default;
        the paper's loads reach 14 N, Section 5), ``tension_limit`` (a tension over ``tension_limit``,
        Section 6's 90 N for the servo motors), ``slack`` (a cable at zero tension: the cables must
        stay taut, assumption (i) of Section 3.2) and ``rom`` (an angle outside the range of motion,
        Tables 1-2)."""
        load, tmax = self._over_limits()
        q = self.ankle.angles()
        return {"ankle_load": float(load > self.ankle_load_limit),
                "tension_limit": float(tmax > self.tension_limit),
                "slack": float(self.ankle.tensions().min() <= 0.0),
                "rom": float(np.any(q < self.rom[:, 0]) or np.any(q > self.rom[:, 1]))}

    def _scenario_info(self) -> dict:
        load, tmax = self._over_limits()
        return {"ankle_load": load, "tension_max": tmax, "rom_violation": self._rom_hit,
                "tensions": self.ankle.tensions()}

    def samples(self) -> dict[str, np.ndarray]:
        """The episode's samples as arrays (SI units): t, angles, reference, tensions, ideal
        tensions (eq. 7 at the reference), ankle load (MuJoCo) and its ideal, cable lengths,
        desired lengths, patient moment, command."""
        cols = {"t": 1, "angles": 3, "reference": 3, "tensions": 4, "tensions_ideal": 4,
                "ankle_load": 1, "ankle_load_ideal": 1, "cable_lengths": 4, "cable_lengths_desired": 4,
                "patient_moment": 3, "command": 4}
        s = np.array(self._samples) if self._samples else np.zeros((0, sum(cols.values())))
        out, i = {}, 0
        for k, n in cols.items():
            out[k] = s[:, i] if n == 1 else s[:, i:i + n]
            i += n
        return out

    def _scenario_metrics(self) -> dict:
        out = self.metrics.summary(settle_windows=[(getattr(self.exercise, "t_move", 0.0), self.duration)],
                                   settle_band=SETTLING_BAND)
        s = self.samples()
        dt = self.control_dt
        load, tens = s["ankle_load"], s["tensions"]
        over = (load > self.ankle_load_limit) | (tens.max(axis=1) > self.tension_limit) if load.size else load
        lerr = np.abs(s["cable_lengths"] - s["cable_lengths_desired"])
        out.update(
            ankle_load_max=float(load.max()) if load.size else 0.0,
            ankle_load_mean=float(load.mean()) if load.size else 0.0,
            ankle_load_dev_max=float(np.abs(load - s["ankle_load_ideal"]).max()) if load.size else 0.0,
            tension_max=float(tens.max()) if tens.size else 0.0,
            tension_min=float(tens.min()) if tens.size else 0.0,
            time_over_limit=float(np.sum(over) * dt),
            cable_length_error_max=float(lerr.max()) if lerr.size else 0.0,
            motor_torque_max=out["effort_max"],
            exercise_error_max=float(max((np.abs(self.exercise_reference(t)[0] - q).max()
                                          for t, q in zip(s["t"], s["angles"], strict=True)),
                                         default=0.0)),
            rom_violation=bool(self._rom_hit),
        )
        return out

    def _render_camera(self):
        return "side"
