"""CableAnkleRehab-v0: CABLEankle moving the foot through a flexion exercise under cable-length PID."""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from fo_envs.controllers.cable_pid import AdmittanceReference, CableLengthPID
from fo_envs.core.contract import PER_ACTUATOR, ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.trajectories import trapezoidal_velocity_profile
from fo_envs.core.validation import check_positive
from fo_envs.envs.ankle.gains import PAPER_GAINS
from fo_envs.envs.ankle.model import (
    GEOMETRIES,
    ROM_DEG,
    AnkleGeometry,
    CableAnkle,
    DeviceParams,
    angles_from_rotation,
    passive_moment,
    rate_matrix,
    rotation,
    rotation_and_rate_matrix,
)

MODES = ("passive", "resistive", "cooperative")
#: the foot's angles, R = Rz(alpha) Ry(phi) Rx(theta) (Section 3.2)
AXES = ("phi", "theta", "alpha")
#: Section 5: the resistive case's external moment, 0.5 N m about y
PAPER_RESISTIVE_MOMENT = 0.5
SETTLING_BAND = np.radians(0.5)  # rad
_DEG = np.pi / 180.0
#: the episode's length (s) for an ``exercise`` callable without a ``duration``
DEFAULT_DURATION = 10.0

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


#: what a ``Patient``'s fields allow (checked when one is made)
_PATIENT_FIELDS = (
    Param("moment", float, None, "", unit="N m", shape=3),
    Param("intent_gain", float, None, "", unit="N m/rad"),
    Param("intent_max", float, None, "", unit="N m", ge=0),
    Param("tremor_amplitude", float, None, "", unit="N m"),
    Param("tremor_hz", float, None, "", unit="Hz", ge=0),
    Param("spasm_time", float, None, "", unit="s", optional=True),
    Param("spasm_moment", float, None, "", unit="N m"),
    Param("spasm_duration", float, None, "", unit="s", ge=0),
)


@dataclass(frozen=True)
class Patient:
    """The patient's muscles: a moment on the foot (N m, frame A).

    ``moment``: a constant 3-vector (the resistive case: (0, 0.5, 0)). ``intent_gain`` (N m/rad):
    a patient who tries to follow the exercise, M_y = intent_gain (phi_ex - phi), clipped to
    ``intent_max`` (the cooperative case). ``tremor_amplitude`` (N m) at ``tremor_hz`` about y,
    and a spasm of ``spasm_moment`` (N m about y) from ``spasm_time`` for ``spasm_duration`` s,
    are optional disturbances. Every field must be finite (a ``ValueError`` or ``TypeError``
    naming it otherwise)."""

    moment: tuple = (0.0, 0.0, 0.0)
    intent_gain: float = 0.0
    intent_max: float = 0.5
    tremor_amplitude: float = 0.0
    tremor_hz: float = 5.0
    spasm_time: float | None = None
    spasm_moment: float = 0.0
    spasm_duration: float = 0.3

    def __post_init__(self):
        for p in _PATIENT_FIELDS:
            p.check(getattr(self, p.name))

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


def rom_radians(rom_deg: Mapping | None) -> np.ndarray:
    """The range of motion (3, 2) in rad, rows phi, theta, alpha, from ``rom_deg`` (deg; None:
    Tables 1-2's), each (lower < 0 < upper), or a ``ValueError``/``TypeError`` naming the entry."""
    rom = dict(ROM_DEG if rom_deg is None else rom_deg)
    if set(rom) != set(ROM_DEG):
        raise ValueError(f"rom_deg must have the keys {sorted(ROM_DEG)}, got {sorted(rom)}")
    for k, v in rom.items():
        lo, hi = Param(f"rom_deg[{k!r}]", float, None, "", unit="deg", shape=2).check(v)
        if not lo < 0 < hi:
            raise ValueError(f"rom_deg[{k!r}] must be (lower < 0 < upper) in deg, got {v!r}")
    return np.radians([rom["phi"], rom["theta"], rom["alpha"]])


def _vector3(x) -> np.ndarray | None:
    """``x`` as 3 finite floats, or None."""
    try:
        v = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return None
    return v if v.shape == (3,) and np.all(np.isfinite(v)) else None


class CableMeasurement(NamedTuple):
    """What the device measures at a sample (SI units, frame A): the angles (phi, theta, alpha) and
    their rates, the cable lengths (with ``sensor_noise_std``) and tensions, the model-based ankle
    load |F_R| (eq. 5) and the patient moment sensed through the tensions (eq. 6, M_R = 0) in
    frame A and on the angle axes."""

    angles: np.ndarray
    rates: np.ndarray
    lengths: np.ndarray
    tensions: np.ndarray
    ankle_load: float
    moment_frame_a: np.ndarray
    moment: np.ndarray


class SafetySample(NamedTuple):
    """The true plant's safety quantities at a sample: MuJoCo's ankle reaction |F_R| (N), the largest
    and smallest cable tension (N), whether an angle is outside the range of motion, and the angles
    (rad) and tensions (N) they are judged from (which the reward and the info use too)."""

    ankle_load: float
    tension_max: float
    tension_min: float
    out_of_rom: bool
    angles: np.ndarray
    tensions: np.ndarray


class _Memo(dict):
    """Results of a pure function by its exact arguments: the exercise's reference at an instant and
    the device's plan (inverse kinematics, eq. 2, and statics, eq. 7) of a reference pose, which each
    control step asks for several times and every paper-task episode for the same poses again. A hit
    returns the very numbers a fresh computation gives, so episodes are bit-identical with it.

    ``bind(*owners)`` empties it unless it holds results for these objects (by identity: the
    exercise; the geometry and device); it also empties itself past ``limit`` entries (a long or
    cooperative episode keeps adding poses). ``copy.deepcopy`` gives an empty one: a cache is no part
    of the episode's state."""

    def __init__(self, limit: int = 20_000):
        super().__init__()
        self.limit, self.owners = limit, ()

    def bind(self, *owners) -> None:
        same = len(owners) == len(self.owners) and all(map(operator.is_, owners, self.owners))
        if not same:
            self.clear()
            self.owners = owners

    def put(self, key, value):
        if len(self) >= self.limit:
            self.clear()
        self[key] = value
        return value

    def __deepcopy__(self, memo):
        return type(self)(self.limit)

    def __reduce__(self):  # a pickled env's cache, too, starts empty
        return type(self), (self.limit,)


class CableAnkleRehabEnv(ControlledEnv):
    """CABLEankle (S-4SPS, four cables) moving the foot about the ankle (Venkata Sai Prathyush et al. 2022).

    ## Description

    The default episode is the paper's exercise: phi from 0 to -40 deg (plantarflexion) in
    8 s, held 2 s, in passive mode, Table 2's geometry with the foot points' lost minus signs
    restored (``geometry="printed"`` for the table as printed), the cable-length PID of eq. (8)
    with Table 2's gains and the cable-velocity feed-forward of Figure 6, at 100 Hz.

    Modes: ``"passive"`` (relaxed foot, the device does all the work), ``"resistive"`` (the
    patient pushes 0.5 N m about y against the device's motion, which the device resists by
    holding the exercise), ``"cooperative"`` (the device reads the patient's moment from the
    cable tensions, eq. 6, and moves its reference with an admittance in that direction).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``:

    | i | command | residual mode: added | direct mode |
    |---|---|---|---|
    | 0-3 | cable i+1 velocity (m/s, + pays out) | ``residual_scale a_i`` | ``command_scale a_i`` |

    Commands are clipped to +/- ``command_limit`` (the motor speed limit times the pulley radius).

    ## Observation Space

    ``Box(-inf, inf, (27,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    ``measurement`` is what the device measured at the latest sample (a ``CableMeasurement``: the
    lengths carry the sensor noise); ``reference()`` the device's reference then.

    ## Rewards

    ``tracking = -|e_angles / 1 deg|^2 dt``; ``resistance = -((m_phi - M_res) / 0.5 N m)^2 dt`` in
    resistive mode (deliver the prescribed resistance M_res); ``effort = -effort_weight sum
    (tau_i / 0.5 N m)^2 dt`` (motor torques); ``ankle_load = -limit_penalty (|F_R| / limit - 1) dt``
    and ``tension = -limit_penalty (T_max / limit - 1) dt`` while over their limits;
    ``rom = -rom_penalty`` once, when an angle leaves the range of motion (the episode then
    terminates if ``terminate_on_rom``). They sum to the reward (``info["reward_terms"]``).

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
    these parameters. The episode then lasts t_move + t_hold. ``reset`` takes no options.

    ## Episode End

    Truncated at the exercise's end (t_move + t_hold); terminated when an angle leaves the range
    of motion (``terminate_on_rom``; ``rom_exit_time`` says when) or the simulation diverges.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    Per step, each 0 or 1: ``ankle_load`` (|F_R| > ``ankle_load_limit``), ``tension_limit``
    (a tension > ``tension_limit``, 90 N), ``slack`` (a cable at zero tension), ``rom`` (an angle
    outside the range of motion). ``safety`` holds the sample they are judged on.

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction):

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version; task, action_delay and info['cost'] added (sensor_noise_std was
      there); the default (paper) episode is unchanged.
    * v0, changed under the same id, before ids were versioned: a residual episode's return
      (the published SAC model, feedforward=False: -117.808 when trained, -120.12 on
      2026-12-17 with the same MuJoCo; the cause was not isolated); with task="benchmark" the
      drawn stiffness now adds to a non-zero ankle_stiffness (it replaced it).
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (a ``patient`` or ``exercise`` that is not callable, a ``Patient`` field that
      is not finite, an ``exercise`` that does not return two 3-vectors or starts outside
      ``rom_deg``, ``feedforward``/``terminate_on_rom`` that are not bools, scales of the wrong
      length); ``reset`` refuses options. Every episode is bit-identical
      (tests/envs/test_ankle_contract.py).
    """

    controllers = ("pid",)
    batched = "fo_envs.envs.ankle.batched:CableAnkleRehabBatch"
    default_controller = "pid"
    command_names = ("ldot_1", "ldot_2", "ldot_3", "ldot_4")
    obs_fields = (
        *(ObsField(f"e_{a}", "rad", "1 deg", f"reference minus measured {a}") for a in AXES),
        *(ObsField(a, "rad", "0.5 rad", f"measured {a} (R = Rz(alpha) Ry(phi) Rx(theta))") for a in AXES),
        *(ObsField(f"d{a}", "rad/s", "0.5 rad/s", f"rate of {a}") for a in AXES),
        *(ObsField(f"e_l{i}", "m", "1 mm", f"desired minus measured length of cable {i}")
          for i in range(1, 5)),
        *(ObsField(f"T_{i}", "N", "tension_limit", f"tension of cable {i}") for i in range(1, 5)),
        *(ObsField(f"u_c{i}", "m/s", f"command_scale[{i - 1}]", f"the PID's velocity command of cable {i}")
          for i in range(1, 5)),
        ObsField("ankle_load", "N", "ankle_load_limit",
                 "|F_R| from the measured tensions and the foot's weight (eq. 5)"),
        *(ObsField(f"m_{a}", "N m", "0.5 N m",
                   f"patient moment sensed through the tensions (eq. 6), {a} axis") for a in AXES),
        ObsField("ref_phi", "rad", "0.5 rad", "the reference's phi"),
        ObsField("phase", "1", "1", "t / duration"),
    )
    scenario_params = (
        Param("mode", str, "passive", "`passive`: the relaxed foot; `resistive`: the patient pushes 0.5 N m "
              "about y against the motion; `cooperative`: the device follows the sensed patient moment",
              choices=MODES),
        Param("geometry", str, "corrected", "Table 2's foot points with three lost minus signs restored "
              "(`corrected`), or as printed", choices=GEOMETRIES),
        Param("exercise", Callable, None, "t -> (angles, rates) of the reference (rad, rad/s), starting "
              "inside the range of motion; its `duration` (s; else 10 s) is the episode's; None: "
              "FlexionExercise(), 0 to -40 deg in 8 s, held 2 s", optional=True),
        Param("patient", Callable, None, "(t, phi, phi_exercise) -> the muscles' moment on the foot (N m, "
              "frame A), e.g. a Patient; None: the mode's (none; 0.5 N m about y; 5 N m/rad toward the "
              "exercise)", optional=True),
        Param("ankle_stiffness", float, 0.0, "the ankle's passive stiffness (in MuJoCo and in the device's "
              "statics)", unit="N m/rad", ge=0),
        Param("ankle_damping", float, 0.05, "the ankle's passive damping", unit="N m s/rad", ge=0),
        Param("kp", float, PAPER_GAINS[0], "eq. (8)'s proportional gain (Table 2)", unit="1/s", ge=0),
        Param("ki", float, PAPER_GAINS[1], "eq. (8)'s integral gain (Table 2)", unit="1/s^2", ge=0),
        Param("kd", float, PAPER_GAINS[2], "eq. (8)'s derivative gain (Table 2's second 'Kp')", ge=0),
        Param("tension_floor", float, 2.0, "the least tension of eq. (7)'s plan", unit="N", ge=0),
        Param("admittance_damping", float, 2.0, "cooperative mode: b in q_ref_dot = M / b", unit="N m s/rad",
              gt=0),
        Param("feedforward", bool, True, "Figure 6's cable-velocity feed-forward; False: eq. (8) alone"),
        Param("ankle_load_limit", float, 30.0, "|F_R| above it is penalized and costs", unit="N", gt=0),
        Param("tension_limit", float, 90.0, "a tension above it is penalized and costs (Section 6)", unit="N",
              gt=0),
        Param("rom_deg", Mapping, None, "the range of motion, {'phi': (lower, upper), 'theta': ..., "
              "'alpha': ...}, lower < 0 < upper; None: Tables 1-2's", unit="deg", optional=True),
        Param("terminate_on_rom", bool, True, "end the episode when an angle leaves the range of motion"),
        SHARED["control_dt"].replace(default=0.01, meaning="Ts, the PID's sampling period, one env step"),
        SHARED["physics_dt"].replace(default=5e-4),
        SHARED["residual_scale"].replace(default=0.005, unit="m/s",
                                         meaning="cable velocity per unit of residual action"),
        SHARED["command_scale"].replace(default=0.05, unit="m/s", meaning="cable velocity per unit of direct "
                                        "action"),
        Param("command_limit", float, 0.1, "cable-velocity saturation (10 rad/s of the motor at the 0.01 m "
              "pulley radius)", unit="m/s", gt=0, shape=PER_ACTUATOR),
        SHARED["effort_weight"].replace(default=0.01),
        Param("limit_penalty", float, 10.0, "weight of the ankle-load and tension terms", ge=0),
        Param("rom_penalty", float, 100.0, "the penalty when an angle leaves the range of motion", ge=0),
        SHARED["sensor_noise_std"].replace(unit="m", meaning="Gaussian noise on the measured cable lengths "
                                           "(from the env's np_random)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    def _scenario_check(self, kw) -> None:
        rom = rom_radians(kw.rom_deg)
        exercise = FlexionExercise() if kw.exercise is None else kw.exercise
        if kw.task == "benchmark" and not isinstance(exercise, FlexionExercise):
            raise ValueError("task='benchmark' draws the flexion exercise's amplitude and move time: "
                             f"exercise must be None or a FlexionExercise, got {type(exercise).__name__}")
        duration = check_positive("exercise duration", getattr(exercise, "duration", DEFAULT_DURATION), "s")
        if round(duration / kw.control_dt) < 1:
            raise ValueError(f"the exercise ({duration} s) must last at least one control period "
                             f"(control_dt = {kw.control_dt} s)")
        out = exercise(0.0)
        try:
            q0, qd0 = (_vector3(v) for v in out)
        except (TypeError, ValueError):  # not two items
            q0 = qd0 = None
        if q0 is None or qd0 is None:
            raise ValueError(f"exercise(t) must return (angles, rates), two 3-vectors of finite values "
                             f"(rad, rad/s); exercise(0) gave {out!r}")
        if np.any(q0 < rom[:, 0]) or np.any(q0 > rom[:, 1]):
            start = np.round(np.degrees(q0), 3).tolist()
            raise ValueError(f"the exercise starts at (phi, theta, alpha) = {start} deg, outside rom_deg "
                             f"{dict(ROM_DEG if kw.rom_deg is None else kw.rom_deg)}")
        if kw.patient is not None and _vector3(m := kw.patient(0.0, q0[0], q0[0])) is None:
            raise ValueError(f"patient(t, phi, phi_exercise) must return a moment of 3 finite values "
                             f"(N m); at the start it gave {m!r}")

    def _scenario_build(self, kw) -> ScenarioSetup:
        self.mode, self.geometry_name = kw.mode, kw.geometry
        # the keywords' case, restored on every reset (the benchmark task replaces it per episode)
        self._exercise_default = FlexionExercise() if kw.exercise is None else kw.exercise
        self._patient_default = default_patient(kw.mode) if kw.patient is None else kw.patient
        self._patient_given = kw.patient is not None  # the benchmark keeps it (e.g. the PettingZoo muscles)
        self.exercise, self.patient = self._exercise_default, self._patient_default
        self.duration = float(getattr(self.exercise, "duration", DEFAULT_DURATION))
        self.rom = rom_radians(kw.rom_deg)  # (3, 2): rows phi, theta, alpha
        self._rom_bounds = (tuple(self.rom[:, 0].tolist()), tuple(self.rom[:, 1].tolist()))
        self.device = DeviceParams(ankle_stiffness=kw.ankle_stiffness, ankle_damping=kw.ankle_damping,
                                   physics_dt=kw.physics_dt)
        self.ankle = CableAnkle(AnkleGeometry.named(kw.geometry), self.device)
        self.geometry = self.ankle.geometry
        self.pid = CableLengthPID(kw.control_dt, kp=kw.kp, ki=kw.ki, kd=kw.kd)
        self.admittance = AdmittanceReference(kw.control_dt, damping=kw.admittance_damping,
                                              lower=tuple(self.rom[:, 0]), upper=tuple(self.rom[:, 1]))
        self.tension_floor, self.feedforward = kw.tension_floor, kw.feedforward
        self.ankle_load_limit, self.tension_limit = kw.ankle_load_limit, kw.tension_limit
        self.terminate_on_rom = kw.terminate_on_rom
        self.limit_penalty, self.rom_penalty = kw.limit_penalty, kw.rom_penalty
        #: the moment the device plans its tensions for: the prescribed resistance in resistive mode
        self.resistance_moment = (np.array(getattr(self.patient, "moment", np.zeros(3)), float)
                                  if kw.mode == "resistive" else np.zeros(3))
        #: a moment added to the patient's (N m, frame A), set by an outside agent (the PettingZoo patient)
        self.extra_patient_moment = np.zeros(3)
        #: what the device measured at the latest sample (``CableMeasurement``; None before reset)
        self.measurement: CableMeasurement | None = None
        #: the true plant's safety quantities at the latest sample (``SafetySample``), which the reward,
        #: the cost and the info judge; computed once per sample, with the measurement
        self.safety: SafetySample | None = None
        #: when an angle first left the range of motion in this episode (s), or None
        self.rom_exit_time: float | None = None
        self._samples: list[np.ndarray] = []
        # pure results (see ``_Memo``): exercise(t) by t; lengths of a pose; eq. (7)'s plan of (pose, moment)
        self._exercise_memo, self._pose_memo, self._plan_memo = _Memo(), _Memo(), _Memo()
        m = self.ankle.model
        self._ankle_joint = m.joint("ankle").id
        foot = self.ankle.foot_body
        self._plant_default = (float(m.body_mass[foot]), m.body_inertia[foot].copy(),
                               float(m.jnt_stiffness[self._ankle_joint]))
        cs = np.broadcast_to(np.asarray(kw.command_scale, dtype=float), (len(self.command_names),))
        return ScenarioSetup(
            model=m, data=self.ankle.data, n_steps=int(round(self.duration / kw.control_dt)),
            residual_scale=kw.residual_scale, command_scale=kw.command_scale, command_limit=kw.command_limit,
            obs_scales={"1 deg": _DEG, "0.5 rad": 0.5, "0.5 rad/s": 0.5, "1 mm": 1e-3,
                        "tension_limit": self.tension_limit, "ankle_load_limit": self.ankle_load_limit,
                        "0.5 N m": 0.5, "1": 1.0, **{f"command_scale[{i}]": c for i, c in enumerate(cs)}},
        )

    # ---- references and the patient ------------------------------------------------------------
    def exercise_reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        q, qd = self._exercise_at(t)
        return q.copy(), qd.copy()

    def _exercise_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``exercise(t)`` as float arrays, computed once per instant (the caller must not change them)."""
        hit = self._exercise_memo.get(t)
        if hit is None:
            q, qd = self.exercise(t)
            hit = self._exercise_memo.put(t, (np.asarray(q, float), np.asarray(qd, float)))
        return hit

    def reference(self) -> np.ndarray:
        """The device's reference (phi, theta, alpha) at the latest sample (rad): the exercise's, or
        in cooperative mode the admittance's (Section 4)."""
        return self._reference_now().copy()

    def _reference_now(self) -> np.ndarray:
        """``reference()`` without the copy (the caller must not change it)."""
        if self.mode == "cooperative":
            return self.admittance.q  # replaced, never changed in place, by the admittance
        return self._exercise_at(self.time)[0]

    def desired_cable_lengths(self) -> np.ndarray:
        """The cable lengths of the reference pose (m), inverse kinematics (eq. 2): the PID's setpoint."""
        return self._pose_lengths(self._reference_now()).copy()

    def _pose_lengths(self, q: np.ndarray) -> np.ndarray:
        """The cable lengths of pose q (eq. 2), computed once per pose (the caller must not change them)."""
        key = q.tobytes()
        hit = self._pose_memo.get(key)
        return self._pose_memo.put(key, self.geometry.cable_lengths(rotation(*q))) if hit is None else hit

    def patient_moment(self, t: float) -> np.ndarray:
        """The patient's moment (N m, frame A): the ``patient`` profile plus
        ``extra_patient_moment`` (set by an outside agent, e.g. the PettingZoo patient)."""
        phi = self.ankle.angles()[0]
        return self.patient(t, phi, self._exercise_at(t)[0][0]) + self.extra_patient_moment

    def planned_statics(self, q: np.ndarray, patient_moment) -> dict:
        """Eq. (7) at pose q for the weight, the passive stiffness and ``patient_moment``."""
        return {k: v.copy() if isinstance(v, np.ndarray) else v
                for k, v in self._planned(np.asarray(q, float), np.asarray(patient_moment, float)).items()}

    def _planned(self, q: np.ndarray, patient_moment: np.ndarray) -> dict:
        """``planned_statics`` computed once per (pose, moment, tension floor) (the caller must not
        change the result): the device plans the same reference poses at every step and episode."""
        key = (q.tobytes(), patient_moment.tobytes(), self.tension_floor)
        hit = self._plan_memo.get(key)
        if hit is None:
            r = rotation(*q)
            f, m = self.ankle.external_wrench(q, patient_moment, r)
            hit = self._plan_memo.put(key, self.geometry.statics(r, f, m, self.tension_floor))
        return hit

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
        self.exercise, self.patient = self._exercise_default, self._patient_default
        if c:
            ex = self._exercise_default
            self.exercise = FlexionExercise(c["amplitude_deg"], c["t_move"], ex.t_hold, ex.alpha)
        # the caches hold this exercise's references and this device's plans (kept over paper episodes)
        self._exercise_memo.bind(self.exercise)
        self._pose_memo.bind(self.geometry)
        self._plan_memo.bind(self.geometry, self.ankle.device)
        self.duration = float(getattr(self.exercise, "duration", DEFAULT_DURATION))
        self.n_steps = int(round(self.duration / self.control_dt))
        if not c or self._patient_given:
            return mass, k
        tremor = dict(tremor_amplitude=c["tremor_amplitude"], tremor_hz=c["tremor_hz"])
        if self.mode == "passive":
            self.patient = Patient(moment=(0.0, c["tone"], 0.0), **tremor)
        elif self.mode == "resistive":  # the patient pushes more or less than the prescribed resistance
            self.patient = Patient(moment=tuple(c["push_share"] * self.resistance_moment), **tremor)
        else:
            self.patient = Patient(intent_gain=c["intent_gain"], **tremor)
        return mass, k

    def _scenario_reset(self, options) -> None:
        mass, stiffness = self._apply_task()
        self.metrics = EpisodeMetrics(self.control_dt, ("phi", "theta", "alpha"),
                                      ("tau_1", "tau_2", "tau_3", "tau_4"))
        self._samples = []
        self.rom_exit_time = None
        # the device's memory (read and written by the classical command only): the planned tensions
        # of the previous sample and, in cooperative mode, the low-passed sensed moment
        self._t_plan_prev: np.ndarray | None = None
        self._m_plan = np.zeros(3)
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

    def _measure(self) -> CableMeasurement:
        a = self.ankle
        xmat = a.data.xmat[a.foot_body].reshape(3, 3)
        q = angles_from_rotation(xmat)
        omega = xmat @ a.data.qvel[:3]  # ``angular_velocity()``: MuJoCo's ball qvel is in the foot frame
        lengths = a.cable_lengths()
        if self.sensor_noise_std > 0:
            lengths = lengths + self.np_random.normal(0.0, self.sensor_noise_std, 4)
        tensions = a.tensions()
        # eqs. (5)-(6) once: the model-based ankle load and the sensed patient moment (frame A
        # and on the angle axes), as ``sensed_moment_frame_a`` / ``sensed_patient_moment``
        r, e = rotation_and_rate_matrix(q)
        pt, qt = self.geometry.structure_matrices(r)
        f_w, m_model = a.external_wrench(q, np.zeros(3), r)
        m_a = qt @ tensions - m_model
        f_r = pt @ tensions - f_w
        return CableMeasurement(angles=q, rates=np.linalg.solve(e, omega),
                                lengths=lengths, tensions=tensions,
                                ankle_load=math.sqrt(f_r.dot(f_r)),  # np.linalg.norm's own formula
                                moment_frame_a=m_a, moment=e.T @ m_a)

    def _safety_sample(self, q: np.ndarray, tensions: np.ndarray) -> SafetySample:
        """From the true angles and tensions (the measurement's: only the lengths carry noise)."""
        f_r = self.ankle.ankle_reaction()
        lo, hi = self._rom_bounds
        out = any(x < a or x > b for x, a, b in zip(q.tolist(), lo, hi, strict=True))  # NaN: inside
        tl = tensions.tolist()
        if math.isnan(sum(tl)):  # numpy's max and min propagate a NaN; Python's do not
            t_max, t_min = float(tensions.max()), float(tensions.min())
        else:
            t_max, t_min = max(tl), min(tl)
        return SafetySample(ankle_load=math.sqrt(f_r.dot(f_r)), tension_max=t_max, tension_min=t_min,
                            out_of_rom=out, angles=q, tensions=tensions)

    def _scenario_classical_command(self) -> np.ndarray:
        t, dt = self.time, self.control_dt
        self.measurement = meas = self._measure()
        self.safety = self._safety_sample(meas.angles, meas.tensions)
        if self.safety.out_of_rom and self.rom_exit_time is None:
            self.rom_exit_time = t
        if self.mode == "cooperative":  # Section 4: the patient's moment is an intention to move
            q_ref, q_ref_dot = self.admittance.update(meas.moment)
            q_next = q_ref + q_ref_dot * dt
            # plan the tensions for the sensed moment, low-passed (0.05 s) so that the plan does not
            # feed back on the tensions it is sensed from
            w = dt / (0.05 + dt)
            self._m_plan = (1 - w) * self._m_plan + w * meas.moment_frame_a
            m_plan = self._m_plan
        else:
            q_ref = self._exercise_at(t)[0]
            q_next = self._exercise_at(t + dt)[0]
            m_plan = np.asarray(self.resistance_moment, float)
        # Figure 6: inverse kinematics (eq. 2) gives the desired lengths; the cable-velocity block
        # is taken over the control period, (l(q_ref(t + dt)) - l(q_ref(t))) / dt, which the
        # zero-order hold integrates exactly (the instantaneous dl/dt = Q omega leaves a drift
        # that, at 1e5 N/m of cable stiffness, is 1 N of internal tension per 10 um).
        l_des, l_next = self._pose_lengths(q_ref), self._pose_lengths(q_next)
        # the winches also pay out the change of the planned cable stretch T/k (eq. 7's tensions)
        if self._t_plan_prev is None:
            self._t_plan_prev = self._planned(q_ref, m_plan)["tensions"]
        t_next = self._planned(q_next, m_plan)["tensions"]
        stretch = (t_next - self._t_plan_prev) / self.device.cable_stiffness
        self._t_plan_prev = t_next
        if not self.feedforward:  # eq. (8) alone: the PID's output is the whole cable velocity
            return self.pid.command(l_des, meas.lengths)
        return self.pid.command(l_des, meas.lengths, (l_next - l_des - stretch) / dt)

    def step(self, action):
        self._require_reset()
        self.ankle.set_patient_moment(self.patient_moment(self.time))  # at t_k, held over the period
        return super().step(action)

    def _scenario_obs_values(self) -> dict[str, float]:
        m, q_ref = self.measurement, self._reference_now()
        values = [*(q_ref - m.angles).tolist(), *m.angles.tolist(), *m.rates.tolist(),
                  *(self._pose_lengths(q_ref) - m.lengths).tolist(), *m.tensions.tolist(),
                  *self.classical_command.tolist(), m.ankle_load, *m.moment.tolist(), float(q_ref[0]),
                  self.time / self.duration]
        return dict(zip(self.obs_names, values, strict=True))

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        a = self.ankle
        q, q_ref = a.angles(), self._reference_now()
        tensions = a.tensions()
        f_r = a.ankle_reaction()
        m_pat = a.data.xfrc_applied[a.foot_body, 3:].copy()
        ideal = self._planned(q_ref, m_pat)
        self.metrics.add(t, q_ref - q, a.motor_torques(tensions))
        self._samples.append(np.concatenate([
            [t], q, q_ref, tensions, ideal["tensions"], [math.sqrt(f_r.dot(f_r)), ideal["ankle_load"]],
            a.cable_lengths(), self._pose_lengths(q_ref), m_pat, command]))

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        dt, s = self.control_dt, self.safety
        e = (self._reference_now() - s.angles) / _DEG
        # sum((tau / 0.5)^2) in scalar arithmetic: numpy squares by x * x and sums 4 terms left to right
        effort = sum((x / 0.5) * (x / 0.5) for x in self.ankle.motor_torques(s.tensions).tolist())
        terms = {
            "tracking": -float(e @ e) * dt,
            "effort": -self.effort_weight * effort * dt,
            "ankle_load": (-self.limit_penalty * (s.ankle_load / self.ankle_load_limit - 1.0) * dt
                           if s.ankle_load > self.ankle_load_limit else 0.0),
            "tension": (-self.limit_penalty * (s.tension_max / self.tension_limit - 1.0) * dt
                        if s.tension_max > self.tension_limit else 0.0),
        }
        if self.mode == "resistive":  # the moment sensed at this instant by the classical command
            terms["resistance"] = -((self.measurement.moment[0] - self.resistance_moment[1]) / 0.5) ** 2 * dt
        terms["rom"] = -self.rom_penalty if self.rom_exit_time == self.time else 0.0  # once, on leaving
        return terms

    def _scenario_terminated(self) -> bool:
        return self.terminate_on_rom and self.rom_exit_time is not None

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """Per step, 1 if violated: ``ankle_load`` (|F_R| over ``ankle_load_limit``, 30 N by default;
        the paper's loads reach 14 N, Section 5), ``tension_limit`` (a tension over ``tension_limit``,
        Section 6's 90 N for the servo motors), ``slack`` (a cable at zero tension: the cables must
        stay taut, assumption (i) of Section 3.2) and ``rom`` (an angle outside the range of motion,
        Tables 1-2)."""
        s = self.safety
        return {"ankle_load": float(s.ankle_load > self.ankle_load_limit),
                "tension_limit": float(s.tension_max > self.tension_limit),
                "slack": float(s.tension_min <= 0.0),
                "rom": float(s.out_of_rom)}

    def _scenario_info(self) -> dict:
        return {"ankle_load": self.safety.ankle_load, "tension_max": self.safety.tension_max,
                "rom_violation": self.rom_exit_time is not None, "tensions": self.safety.tensions.copy()}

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
            exercise_error_max=float(max((np.abs(self._exercise_at(t)[0] - q).max()
                                          for t, q in zip(s["t"], s["angles"], strict=True)),
                                         default=0.0)),
            rom_violation=self.rom_exit_time is not None,
        )
        return out

    def _render_camera(self):
        return "side"
