"""PuuContact-v0: the 3-PUU translational parallel robot under KD / KDHD / KDHDc impedance control."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fo_envs.controllers.cartesian import ERROR_DERIVATIVES, CartesianImpedanceController
from fo_envs.core.contract import PER_ACTUATOR, ObsField, Param, ScenarioSetup
from fo_envs.core.controlled_env import SHARED, ControlledEnv
from fo_envs.core.metrics import EpisodeMetrics
from fo_envs.core.trajectories import GoReturnSetpoint
from fo_envs.envs.puu.gains import PUU_COMPARISONS, PUU_CONTROLLERS, puu_gains, rotation_z
from fo_envs.envs.puu.model import (
    LEG_MODELS,
    TOOL_OFFSET,
    TOOL_RADIUS,
    ContactSurface,
    PuuParams,
    PuuRobot,
)

CASES = ("A", "B", "C", "contact")
#: per case: stiffness diagonal in P (N/m), external force in W (N), rotation of P about z (deg)
CASE_DEFAULTS = {
    "A": ((1e3, 1e3, 1e3), (0.0, 0.0, 0.0), 0.0),
    "B": ((2e4, 2e4, 1e3), (100.0, 100.0, 100.0), 0.0),
    "C": ((1e3, 2e4, 2e4), (0.0, 100.0, 100.0), 45.0),
    "contact": ((2e4, 2e4, 1e3), (0.0, 0.0, 0.0), 0.0),
}
#: per case: the reference's move from home (m) when ``displacement`` is None (B and C hold home)
CASE_DISPLACEMENT = {"A": (0.1, 0.1, 0.1), "contact": (0.0, 0.0, -0.05)}
#: s: the episode of cases B and C (the paper's Figures 8 and 10) when ``duration`` is None
FORCE_CASE_DURATION = 3.0
#: N/m: the surface of case "contact" when ``surface_stiffness`` is None
CONTACT_SURFACE_STIFFNESS = 5e4
AXES = ("x", "y", "z")
#: the observation's per-axis entries, in _scenario_obs_values' order (vector by vector)
_OBS_VECTOR_NAMES = tuple(f"{prefix}{c}" for prefix in ("e_", "de_", "hde_", "", "d") for c in AXES) + (
    "tau_c_1", "tau_c_2", "tau_c_3", *(f"v_ref_{c}" for c in AXES))
# Observation scales (each entry is divided by its scale to be of order one)
_E_SCALE = 1e-2  # m
_DE_SCALE = 0.1  # m/s
_HE_SCALE = 2e-2  # m s^-1/2
_X_SCALE = 0.1  # m
_XDOT_SCALE = 0.2  # m/s

# task="benchmark" (case A): the ranges of the conditions drawn per episode (uniform; reasons in
# docs/puu.md, "Benchmark task"). The paper's case A (0.1, 0.1, 0.1) m in 0.5 s is a corner of them.
#: m, on each axis: the approach/depart move from home (the paper's is the corner (0.1, 0.1, 0.1))
BENCHMARK_DISPLACEMENT = 0.1
#: m: the shortest move drawn (shorter ones are redrawn: the 2 % settling band would be sub-mm)
BENCHMARK_MIN_DISTANCE = 0.05
BENCHMARK_T_RAMP = (0.5, 1.0)  # s, Table 3's two ramp times
BENCHMARK_T_STOP = (1.5, 3.0)  # s, up to the paper's 3 s; settling takes < 0.4 s (Table 3)
#: kg on the platform (m_mp = 5 kg), unknown to the gravity compensation and to the gains
BENCHMARK_PAYLOAD = (0.0, 0.5)


class PuuMeasurement(NamedTuple):
    """What the controller measured at the latest sample (``PuuContactEnv.measurement``): world
    frame, from the slider encoders (with ``sensor_noise_std``) and the true slider velocities."""

    x: np.ndarray  #: platform position, forward kinematics of the measured sliders (m)
    xdot: np.ndarray  #: platform velocity J_p^-1 qdot (m/s)
    e: np.ndarray  #: x_d - x (m), the controller's error
    de: np.ndarray  #: xdot_d - xdot (m/s)
    tau_g: np.ndarray  #: the gravity compensation at x (N per motor)
    t: float = 0.0  #: the sample's time (s)
    x_d: np.ndarray | None = None  #: the reference position at t (m)
    v_d: np.ndarray | None = None  #: the reference velocity at t (m/s)


class PuuTruth(NamedTuple):
    """MuJoCo's side of the latest sample (``PuuContactEnv.truth``), read by the reward, termination,
    cost, info and the next step's metrics sample (the state is unchanged until that step's physics)."""

    t: float  #: the sample's time (s)
    error: np.ndarray  #: the true error x_d - x of the platform centre (m), ``tracking_error(t)``
    platform: np.ndarray  #: the platform centre (m), ``robot.platform_position()``
    contact_force: np.ndarray  #: ``robot.contact_force()`` (N)
    limit_exceeded: bool  #: the true error beyond ``max_tracking_error`` on an axis


def _axes(prefix: str, unit: str, scale: str, meaning: str) -> tuple[ObsField, ...]:
    return tuple(ObsField(f"{prefix}{c}", unit, scale, f"{meaning}, {c}") for c in AXES)


class PuuContactEnv(ControlledEnv):
    """3-PUU parallel robot under KD / KDHD / KDHDc impedance control (Bruzzone et al. 2022).

    ## Description

    The platform of a purely translational 3-PUU parallel robot is impedance controlled in
    external coordinates: KD (eq. 6), KDHD with a half-derivative damping term (eq. 10), or KDHDc,
    KDHD with the stiffness compensation of eq. 24; the gains are Table 2's (``comparison``), K and
    D diagonal in a principal frame P (eqs. 8, 9, 11). The default episode is the paper's case A,
    comparison I: the reference moves at constant velocity by (0.1, 0.1, 0.1) m in ``t_ramp`` =
    0.5 s, stops 3 s, returns in 0.5 s and stops 3 s (7 s), with isotropic k = 1e3 N/m, Ts = 5 ms,
    n = 10. ``case="B"``: constant reference, force [100, 100, 100] N on the platform from t = 0,
    k = (2e4, 2e4, 1e3) N/m. ``case="C"``: force [0, 100, 100] N, k = (1e3, 2e4, 2e4) N/m in a
    principal frame rotated 45 deg about z (eq. 25). ``case="contact"`` (beyond the paper): the
    reference goes 5 cm down and back (k = (2e4, 2e4, 1e3) N/m) while a 5e4 N/m surface 2 cm below
    the tool stops the platform; the ``surface_*`` keywords set its stiffness, damping, position
    and (tilted) normal.

    ## Action Space

    ``Box(-1, 1, (3,), float32)``:

    | i | actuator | residual mode (default): force added | direct mode: force |
    |---|---|---|---|
    | 0-2 | slider i+1 (along +z) | ``residual_scale[i] * a_i`` (N) | ``command_scale[i] * a_i`` (N) |

    The command is saturated at ``force_limit`` if given (none by default, as in the paper). In
    direct mode it includes the gravity compensation (about 40 N per motor at home).

    ## Observation Space

    ``Box(-inf, inf, (22,), float32)``, each entry divided by its scale (``obs_fields``):

    [[OBSERVATION]]

    The errors, velocities and positions are the controller's (``env.measurement``: the measured
    sliders, with ``sensor_noise_std``); the external force and the payload are not observed.

    ## Rewards

    ``impedance = -|x - x_imp|^2 / (1 mm)^2 * Ts`` with x_imp = x_d + K^-1 (F_ext + F_contact), the
    position the commanded stiffness should give (x_d in free motion);
    ``effort = -effort_weight * sum_i ((tau_i - tau_g,i) / effort_scale)^2 * Ts``;
    ``force_peak = -peak_weight * sum_i max(0, |tau_i - tau_g,i| - force_peak_limit) / effort_scale * Ts``;
    ``safety = -100`` when the true error exceeds ``max_tracking_error`` (the episode ends). They sum
    to the reward (``info["reward_terms"]``).

    ## Starting State

    At rest at home (the reference's start). ``task="benchmark"`` (case A only; uniform draws): the
    move's three components each in [-0.1, 0.1] m (at least 5 cm long), t_ramp 0.5-1 s, t_stop
    1.5-3 s, a payload of 0-0.5 kg on the platform that the gravity compensation does not know; in
    ``env.task_conditions`` and the reset info's ``"conditions"``, not in the observation. ``reset``
    takes no options.

    ## Episode End

    Truncation at the duration: 2 (t_ramp + t_stop), 7 s in case A (4-8 s in the benchmark), 3 s in
    cases B and C. Termination when the true error exceeds ``max_tracking_error`` on an axis or the
    simulation diverges.

    ## Cost (``info["cost"]``, ``info["cost_terms"]``)

    ``tracking_limit``: the true error exceeds ``max_tracking_error`` on an axis (the step that
    terminates); ``force_peak``: a motor's force net of gravity compensation over
    ``force_peak_limit`` (50 N, the reward's limit; Table 3's peaks are 8-50 N, the paper's 100 N
    loads of cases B and C exceed it by design); ``saturation``: a motor at ``force_limit`` (never
    without one: the paper leaves saturation out, Section 6).

    ## Arguments

    Keyword-only (``env.keywords`` holds them as checked; a bad one raises ``ValueError`` or
    ``TypeError`` naming it at construction):

    [[ARGUMENTS]]

    ## Version History

    v0 is the only version: every entry below was made under it, before this project bumped an
    id's version when a default changes what an episode returns; the next such change registers
    v1 and keeps v0 registered (docs/adding_a_scenario.md, Versions).

    * v0: initial version.
    * v0: task, action_delay, sensor_noise_std and info['cost'] added; the default (paper) episode
      is unchanged.
    * v0: on the scenario contract (issue 15): keywords are keyword-only and all checked at
      construction (types, NaN, inf, bounds, lengths; ``surface_normal`` non-zero even without a
      surface); ``reset`` refuses options. Every episode is bit-identical
      (tests/envs/test_puu_contract.py).
    """

    controllers = PUU_CONTROLLERS
    batched = "fo_envs.envs.puu.batched:PuuContactBatch"
    default_controller = "kdhd"
    command_names = ("tau_1", "tau_2", "tau_3")
    obs_fields = (
        *_axes("e_", "m", "0.01", "x_d - x, the platform's error from the measured sliders"),
        *_axes("de_", "m/s", "0.1", "the controller's first derivative of the error"),
        *_axes("hde_", "m s^-1/2", "0.02",
               "the controller's half derivative of the error (GL, filter_order terms)"),
        *_axes("", "m", "0.1", "platform position (measured) minus the home position"),
        *_axes("d", "m/s", "0.2", "platform velocity J_p^-1 qdot"),
        *(ObsField(f"tau_c_{i + 1}", "N", f"command_scale[{i}]",
                   f"the classical force of motor {i + 1} minus its gravity compensation") for i in range(3)),
        *_axes("v_ref_", "m/s", "0.2", "reference velocity"),
        ObsField("phase", "1", "1", "t / duration"),
    )
    scenario_params = (
        Param("case", str, "A", "`A`: free motion (Section 5.2); `B`, `C`: a force on the platform at a "
              "fixed reference (5.3, 5.4); `contact` (beyond the paper): pressing on a surface",
              choices=CASES),
        Param("comparison", str, "I", "Table 2's tuning pair (zeta_KD; zeta_KDHD, psi)",
              choices=tuple(PUU_COMPARISONS)),
        SHARED["action_mode"],
        Param("stiffness", float, None, "k, K's diagonal in the principal frame P (eqs. 8, 11); None: the "
              "case's (A: 1e3; B, contact: (2e4, 2e4, 1e3); C: (1e3, 2e4, 2e4))", unit="N/m", gt=0,
              shape=3, broadcast=True, optional=True),
        Param("external_force", float, None, "force on the platform centre (world frame) from t = 0; "
              "None: the case's (B: (100, 100, 100); C: (0, 100, 100); else 0)", unit="N", shape=3,
              broadcast=True, optional=True),
        Param("principal_rotation_deg", float, None, "rotation of P about z (eq. 25); None: 45 in case C, "
              "else 0", unit="deg", optional=True),
        Param("t_ramp", float, 0.5, "each constant-velocity move of the reference", unit="s", gt=0),
        Param("t_stop", float, 3.0, "each stop after a move", unit="s", gt=0),
        Param("displacement", float, None, "the move from home (cases A, contact); None: (0.1, 0.1, 0.1) "
              "in A, (0, 0, -0.05) in contact", unit="m", shape=3, broadcast=True, optional=True),
        Param("duration", float, None, "episode length; None: 2 (t_ramp + t_stop) in cases A and contact, "
              "3 s in B and C", unit="s", gt=0, optional=True),
        Param("error_derivative", str, "backward", "the controller's D^1 e: `backward` (e_k - e_k-1) / Ts, "
              "`velocity` xdot_d - J_p^-1 qdot", choices=ERROR_DERIVATIVES),
        SHARED["control_dt"].replace(default=0.005, meaning="Ts, the sampling period (the paper's), one "
                                     "env step"),
        SHARED["physics_dt"].replace(default=0.0005),
        Param("filter_order", int, 10, "n, the samples in the half derivative's GL filter", ge=0),
        Param("leg_model", str, "point", "the legs' mass: `point` at mid-length (Table 3's fit), `rod` a "
              "uniform bar, `lumped` half at each end, `massless` (a study variant)", choices=LEG_MODELS),
        Param("base_angles_deg", float, (240.0, 120.0, 0.0), "angles of B_1, B_2, B_3 around the base, "
              "three distinct directions", unit="deg", shape=3),
        Param("sliders_above", bool, True, "the sliders above the platform (the legs hang down to it); "
              "False: below"),
        SHARED["residual_scale"].replace(default=5.0, unit="N", meaning="motor force added per unit of "
                                         "residual action"),
        SHARED["command_scale"].replace(default=100.0, unit="N", meaning="motor force per unit of direct "
                                        "action (the gravity compensation included)"),
        Param("effort_scale", float, 20.0, "force that normalises the effort and force_peak terms",
              unit="N", gt=0),
        SHARED["effort_weight"].replace(default=0.1),
        Param("peak_weight", float, 1.0, "weight of the force_peak term", ge=0),
        Param("force_peak_limit", float, 50.0, "a motor's force net of gravity compensation above which "
              "force_peak penalises and costs", unit="N", gt=0),
        Param("max_tracking_error", float, 0.2, "the true error on an axis beyond which the episode ends "
              "(safety term)", unit="m", gt=0),
        Param("force_limit", float, None, "motor saturation (gravity compensation included); None: none, "
              "as in the paper (Section 6)", unit="N", gt=0, shape=PER_ACTUATOR, optional=True),
        Param("surface_stiffness", float, None, "a compliant surface under the tool; None: none, except "
              f"{CONTACT_SURFACE_STIFFNESS:g} in case contact", unit="N/m", gt=0, optional=True),
        Param("surface_damping", float, 50.0, "the surface's damping", unit="N s/m", ge=0),
        Param("surface_point", float, None, "a point of the surface's top face at rest; None: 2 cm below "
              "the tool at home", unit="m", shape=3, optional=True),
        Param("surface_normal", float, (0.0, 0.0, 1.0), "the surface's normal, towards the robot "
              "(non-zero; tilt it to incline the surface)", shape=3),
        Param("metrics_every_substep", bool, False, "one metrics sample per physics step, not per "
              "control step (slower; the reproduction's)"),
        SHARED["render_mode"],
        SHARED["task"].replace(meaning="`paper`: the case's one episode; `benchmark` (case A only): the "
                               "move, its timing and a payload drawn at reset(seed=...)"),
        SHARED["action_delay"],
        SHARED["sensor_noise_std"].replace(unit="m", meaning="Gaussian noise on the three measured slider "
                                           "positions (from the env's np_random)"),
    )

    # ---- construction (ControlledEnv.__init__ calls these, in this order) ----------------------
    @staticmethod
    def _paper_duration(kw) -> float:
        """The paper task's episode length (s)."""
        if kw.duration is not None:
            return kw.duration
        return 2.0 * (kw.t_ramp + kw.t_stop) if kw.case in CASE_DISPLACEMENT else FORCE_CASE_DURATION

    def _scenario_check(self, kw) -> None:
        if kw.task == "benchmark":
            if kw.case != "A":
                raise ValueError("task='benchmark' is defined for case 'A' (valid: 'A'), "
                                 f"got case {kw.case!r}")
            fixed = [k for k in ("displacement", "duration") if kw[k] is not None]
            fixed += [k for k, v0 in (("t_ramp", 0.5), ("t_stop", 3.0)) if kw[k] != v0]
            if fixed:
                raise ValueError(f"task='benchmark' draws the motion itself; leave {', '.join(fixed)} "
                                 "at the default (or use task='paper' to set them)")
        if round(self._paper_duration(kw) / kw.control_dt) < 1:
            raise ValueError(f"the episode (duration, or 2 (t_ramp + t_stop): {self._paper_duration(kw)} s) "
                             f"must last at least one control period (control_dt = {kw.control_dt} s)")
        try:  # the geometry: three distinct base directions (else a singular Jacobian at home)
            PuuParams(b_angles_deg=kw.base_angles_deg)
        except ValueError as err:
            raise ValueError(f"base_angles_deg={kw.base_angles_deg!r}: {err}") from None
        if np.linalg.norm(kw.surface_normal) < 1e-9:
            raise ValueError(f"surface_normal must be a non-zero 3-vector, got {kw.surface_normal!r}")

    def _scenario_build(self, kw) -> ScenarioSetup:
        k0, f0, rot0 = CASE_DEFAULTS[kw.case]
        self.case, self.comparison = kw.case, kw.comparison
        self.stiffness = np.broadcast_to(np.asarray(k0 if kw.stiffness is None else kw.stiffness, float),
                                         (3,)).copy()
        self.external_force = np.broadcast_to(
            np.asarray(f0 if kw.external_force is None else kw.external_force, float), (3,)).copy()
        self.principal_rotation_deg = rot0 if kw.principal_rotation_deg is None else kw.principal_rotation_deg
        rotation = (None if self.principal_rotation_deg == 0.0
                    else rotation_z(np.deg2rad(self.principal_rotation_deg)))
        # the contact surface (issue item 4): on by default in case "contact", else if given
        surface_stiffness = kw.surface_stiffness
        if surface_stiffness is None and kw.case == "contact":
            surface_stiffness = CONTACT_SURFACE_STIFFNESS
        self.surface = None
        if surface_stiffness is not None:
            home_tip = PuuParams().z_home - TOOL_OFFSET - TOOL_RADIUS
            point = (0.0, 0.0, home_tip - 0.02) if kw.surface_point is None else kw.surface_point
            self.surface = ContactSurface(stiffness=surface_stiffness, damping=kw.surface_damping,
                                          point=point, normal=kw.surface_normal)
        self.robot = PuuRobot(PuuParams(leg_model=kw.leg_model, b_angles_deg=kw.base_angles_deg,
                                        sliders_above=kw.sliders_above),
                              physics_dt=kw.physics_dt, surface=self.surface)
        self.gains = puu_gains(kw.controller, kw.comparison, k=self.stiffness, m=self.robot.params.m_mp,
                               rotation=rotation)
        self.controller = CartesianImpedanceController(
            self.gains, dt=kw.control_dt, n=kw.filter_order, error_derivative=kw.error_derivative)
        #: K in the world frame (N/m) and its inverse, the compliance the reward's x_imp uses
        self.stiffness_matrix = self.gains.matrices()[0]
        self.compliance_matrix = np.linalg.inv(self.stiffness_matrix)
        #: the displacement the commanded stiffness gives under the external force, K^-1 F
        self.commanded_displacement = np.linalg.solve(self.stiffness_matrix, self.external_force)
        move = np.zeros(3)
        if kw.case in CASE_DISPLACEMENT:
            move = CASE_DISPLACEMENT[kw.case] if kw.displacement is None else kw.displacement
        self.reference = GoReturnSetpoint(self.robot.x_home, [np.asarray(move, float)], kw.t_ramp,
                                          kw.t_stop, 0.0)
        self.duration = self._paper_duration(kw)
        # the paper task's; the benchmark draws its own at each reset
        self.paper_reference, self.paper_duration = self.reference, self.duration
        self.effort_scale, self.peak_weight = kw.effort_scale, kw.peak_weight
        self.force_peak_limit, self.max_tracking_error = kw.force_peak_limit, kw.max_tracking_error
        #: what the controller measured at the latest sample (None before the first reset)
        self.measurement: PuuMeasurement | None = None
        #: MuJoCo's platform, true error and contact force at the latest sample (None before the first reset)
        self.truth: PuuTruth | None = None
        command_scale = np.broadcast_to(np.asarray(kw.command_scale, float), (3,))
        return ScenarioSetup(
            model=self.robot.model, data=self.robot.data, n_steps=int(round(self.duration / kw.control_dt)),
            residual_scale=kw.residual_scale, command_scale=kw.command_scale, command_limit=kw.force_limit,
            metrics_every_substep=kw.metrics_every_substep,
            obs_scales={"0.01": _E_SCALE, "0.1": _DE_SCALE, "0.02": _HE_SCALE, "0.2": _XDOT_SCALE, "1": 1.0,
                        **{f"command_scale[{i}]": float(v) for i, v in enumerate(command_scale)}},
        )

    # ---- episode hooks ------------------------------------------------------------------
    def _scenario_sample_task(self, rng: np.random.Generator) -> dict:
        """The benchmark's case-A episode (the class docstring's Starting State; docs/puu.md)."""
        while True:  # redraw a move shorter than BENCHMARK_MIN_DISTANCE (6.5 % of the draws)
            d = rng.uniform(-BENCHMARK_DISPLACEMENT, BENCHMARK_DISPLACEMENT, 3)
            if np.linalg.norm(d) >= BENCHMARK_MIN_DISTANCE:
                break
        out = {f"d{c}": float(v) for c, v in zip(AXES, d, strict=True)}
        out["t_ramp"] = float(rng.uniform(*BENCHMARK_T_RAMP))
        out["t_stop"] = float(rng.uniform(*BENCHMARK_T_STOP))
        out["payload"] = float(rng.uniform(*BENCHMARK_PAYLOAD))
        return out

    def _scenario_reset(self, options) -> None:
        c = self.task_conditions
        if c:  # benchmark: this episode's move and payload
            move = np.array([c["dx"], c["dy"], c["dz"]])
            self.reference = GoReturnSetpoint(self.robot.x_home, [move], c["t_ramp"], c["t_stop"], 0.0)
            self.duration = self.reference.duration
        else:
            self.reference, self.duration = self.paper_reference, self.paper_duration
        self.n_steps = int(round(self.duration / self.control_dt))
        self.robot.set_payload(c.get("payload", 0.0))
        self.robot.set_platform_position(self.reference(0.0)[0])
        self.robot.apply_force(self.external_force)
        self.measurement = self.truth = None
        self.controller.reset()
        self.metrics = EpisodeMetrics(self.metrics_dt, AXES, self.command_names)
        #: per metrics sample of this episode: the platform position and the contact force (m, N)
        self.platform_trace: list[np.ndarray] = []
        self.contact_force_trace: list[np.ndarray] = []

    def _scenario_classical_command(self) -> np.ndarray:
        q, qdot = self.robot.slider_positions(), self.robot.slider_velocities()
        if self.sensor_noise_std > 0:  # the encoders' reading; the velocities stay the true ones
            q = q + self.np_random.normal(0.0, self.sensor_noise_std, 3)
        x = self.robot.forward_kinematics(q)
        jac_inv = np.linalg.inv(self.robot.jacobian(x))  # dx/dq: J_p^-T = (J_p^-1)^T
        t = self.time
        x_d, v_d, _ = self._reference_at(t)
        xdot = jac_inv @ qdot
        m = self.measurement = PuuMeasurement(x=x, xdot=xdot, e=x_d - x, de=v_d - xdot,
                                              tau_g=self.robot.gravity_compensation(x, jac_inv),
                                              t=t, x_d=x_d, v_d=v_d)
        platform = self.robot.platform_position()
        error = x_d - platform  # tracking_error(t)
        self.truth = PuuTruth(t=t, error=error, platform=platform, contact_force=self.robot.contact_force(),
                              limit_exceeded=bool(np.abs(error).max() > self.max_tracking_error))
        return self.controller.command(m.e, m.de, jac_inv, m.tau_g)

    #: (reference, t, reference(t)): the latest value of ``_reference_at``
    _reference_memo = (None, None, None)

    def _reference_at(self, t: float):
        """``self.reference(t)``, computed once per instant (a step asks for the same t up to 6 times)."""
        reference, t_memo, value = self._reference_memo
        if reference is not self.reference or t_memo != t:
            value = self.reference(t)
            self._reference_memo = (self.reference, t, value)
        return value

    def _truth_at(self, t: float) -> PuuTruth | None:
        """``truth`` if it is of instant ``t`` (no physics step since: the next step's first metrics
        sample), else None."""
        s = self.truth
        return s if s is not None and s.t == t else None

    def _scenario_obs_values(self) -> dict[str, float]:
        m, hde = self.measurement, self.controller.last_half_derivative
        x, tau_c = m.x - self.robot.x_home, self.classical_command - m.tau_g
        vectors = (m.e, m.de, hde, x, m.xdot, tau_c, m.v_d)
        values = dict(zip(_OBS_VECTOR_NAMES, [v for vec in vectors for v in vec.tolist()], strict=True))
        values["phase"] = self.time / self.duration
        return values

    def tracking_error(self, t: float) -> np.ndarray:
        """True error x_d(t) - x of the platform centre (m), from MuJoCo's site."""
        return self.reference(t)[0] - self.robot.platform_position()

    def _tracking_limit_exceeded(self) -> bool:
        """The true error, now, beyond ``max_tracking_error`` on an axis."""
        s = self._truth_at(self.time)
        if s is not None:
            return s.limit_exceeded
        return bool(np.abs(self.tracking_error(self.time)).max() > self.max_tracking_error)

    def _scenario_record(self, command: np.ndarray, t: float) -> None:
        # efforts net of the gravity compensation, as the paper reports them (Section 5.1)
        s = self._truth_at(t)
        if s is None:  # a physics step since the sample (metrics_every_substep)
            self.metrics.add(t, self.tracking_error(t), command - self.measurement.tau_g)
            self.platform_trace.append(self.robot.platform_position())
            self.contact_force_trace.append(self.robot.contact_force())
            return
        self.metrics.add(t, s.error, command - self.measurement.tau_g)
        self.platform_trace.append(s.platform)
        self.contact_force_trace.append(s.contact_force)

    def _scenario_reward_terms(self, command: np.ndarray) -> dict[str, float]:
        s = self.truth
        e = s.error
        # x_imp - x, with x_imp = x_d + K^-1 (F_applied + F_contact): the commanded impedance
        f_c = s.contact_force
        dev = e + self.commanded_displacement + (self.compliance_matrix @ f_c if f_c.any() else 0.0)
        net_force = command - self.measurement.tau_g
        net = net_force / self.effort_scale
        over = np.maximum(0.0, np.abs(net_force) - self.force_peak_limit) / self.effort_scale
        terms = {
            "impedance": -float(dev @ dev) / 1e-6 * self.control_dt,
            "effort": -self.effort_weight * float(net @ net) * self.control_dt,
            "force_peak": -self.peak_weight * float(over.sum()) * self.control_dt,
        }
        if s.limit_exceeded:
            terms["safety"] = -100.0
        return terms

    def _scenario_terminated(self) -> bool:
        return self._tracking_limit_exceeded()

    def _scenario_cost_terms(self, command: np.ndarray) -> dict[str, float]:
        """``tracking_limit`` (error over ``max_tracking_error``), ``force_peak`` (a motor's force net
        of gravity compensation over ``force_peak_limit``), ``saturation`` (a motor at ``force_limit``).
        The paper bounds none of them (Section 6); the limits are this env's keywords."""
        net = np.abs(command - self.measurement.tau_g)
        return {"tracking_limit": float(self._tracking_limit_exceeded()),
                "force_peak": float(net.max() > self.force_peak_limit),
                "saturation": float(self._saturated(command))}

    def _scenario_metrics(self) -> dict:
        """Table 3's indices per axis and actuator, plus the steady-state displacement."""
        band = 0.02 * float(np.abs(self.reference.displacements[0]).max()) if self.case == "A" else None
        windows = self.reference.rest_windows() if self.case == "A" else ()
        out = self.metrics.summary(settle_windows=windows, settle_band=band)
        t, e, _ = self.metrics.arrays()
        out["e_tot"] = out["ice"]  # eq. 23
        if band is not None:  # Table 3: after phase 1, per axis
            for c in AXES:
                ts = self.metrics.settling_times(c, windows, band)
                out[f"t_s_{c}"], out[f"t_s_{c}_return"] = float(ts[0]), float(ts[1])
        # steady state: mean displacement from the reference over the last 10 % of the episode
        n_tail = max(1, len(t) // 10)
        disp = -e[-n_tail:].mean(axis=0)
        if self.surface is not None:
            fc = np.array(self.contact_force_trace)
            n = self.surface.unit_normal()
            out["contact_force_max"] = float(np.linalg.norm(fc, axis=1).max()) if len(fc) else 0.0
            # end of the hold (last 10 % of the first stop): force against the impedance's
            tr, ts = self.reference.t_mov, self.reference.t_stop
            hold = (t >= tr + 0.9 * ts) & (t < tr + ts)
            if hold.any():
                pos = np.array(self.platform_trace)[hold]
                x_d = np.array([self.reference(ti)[0] for ti in t[hold]])
                out["contact_force_hold"] = float((fc[hold] @ n).mean())
                impedance = (pos - x_d) @ self.stiffness_matrix.T @ n
                out["contact_force_impedance_hold"] = float(impedance.mean())
        for i, c in enumerate(AXES):
            out[f"x_ss_{c}"] = float(disp[i])
            out[f"x_ss_commanded_{c}"] = float(self.commanded_displacement[i])
        if band is not None:
            out["settling_band"] = band
        return out

    def _scenario_info(self) -> dict:
        info = {"case": self.case}
        if self.surface is not None:
            info["contact_force"] = self.truth.contact_force.copy()
        return info

    def _render_camera(self):
        return "overview"
