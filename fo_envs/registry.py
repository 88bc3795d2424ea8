"""Every environment id, registered in one place, with what `fo-envs list` prints."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial

from gymnasium.envs.registration import load_env_creator, register, registry


@dataclass(frozen=True)
class EnvSpec:
    env_id: str
    entry_point: str
    #: the length of the default episode. Each env ends its own episode (truncated=True) at
    #: the end of its ``duration``, which keyword arguments may change, so the id is
    #: registered without a TimeLimit: a fixed limit would cut a longer episode short.
    max_episode_steps: int
    paper: str
    #: the scenario key: the folder fo_envs/envs/<scenario>, the page docs/<scenario>.md and the name
    #: `fo-envs reproduce` takes (docs/adding_a_scenario.md, "One name per scenario")
    scenario: str
    #: keyword arguments ``gym.make`` passes: an older version of an id, kept registered, is the
    #: same class with its old defaults here (docs/adding_a_scenario.md, Versions); {} for the newest
    kwargs: Mapping = field(default_factory=dict)

    @property
    def env_class(self) -> type:
        """The env's class (imported on first use: ``import fo_envs`` stays light)."""
        return load_env_creator(self.entry_point)

    # every env declares its controllers and default on its class (the scenario contract, issue 15)
    @property
    def controllers(self) -> tuple[str, ...]:
        return tuple(self.env_class.controllers)

    @property
    def default_controller(self) -> str:
        return self.env_class.default_controller


ENVS: dict[str, EnvSpec] = {
    spec.env_id: spec
    for spec in [
        EnvSpec(
            env_id="fo_envs/ScaraTracking-v0",
            entry_point="fo_envs.envs.scara.env:ScaraTrackingEnv",
            max_episode_steps=3120,  # 15.6 s at Ts = 5 ms
            paper="scara-rrfbr-kdhd-cartesian-control (Bruzzone & Nodehi 2022)",
            scenario="scara",
        ),
        EnvSpec(
            env_id="fo_envs/InertialAxis-v0",
            entry_point="fo_envs.envs.inertial_axis.env:InertialAxisEnv",
            max_episode_steps=200,  # 1 s at T = 5 ms
            paper="scara-rrpr-pdd-half-position-control (Bruzzone & Bozzini), Section 2",
            scenario="inertial_axis",
        ),
        EnvSpec(
            env_id="fo_envs/PuuContact-v0",
            entry_point="fo_envs.envs.puu.env:PuuContactEnv",
            max_episode_steps=1400,  # case A: 2 (t_ramp + t_stop) = 7 s at Ts = 5 ms
            paper="3puu-kdhd-impedance-control (Bruzzone, Fanghella & Basso 2022)",
            scenario="puu",
        ),
        EnvSpec(
            env_id="fo_envs/ScaraIsoPath-v0",
            entry_point="fo_envs.envs.rrpr.env:ScaraIsoPathEnv",
            max_episode_steps=1166,  # 2.665 m at 0.25 m/s + 1 s at rest, T = 10 ms
            paper="scara-rrpr-pdd-half-position-control (Bruzzone & Bozzini), Sections 3-4",
            scenario="rrpr",
        ),
        EnvSpec(
            env_id="fo_envs/HybridForce2R-v0",
            entry_point="fo_envs.envs.hybrid_2r.env:HybridForce2REnv",
            max_episode_steps=2000,  # 2 s at Ts = 1 ms
            paper="2r-fractional-hybrid-position-force-control (Fonseca Ferreira & Machado 2003)",
            scenario="hybrid_2r",
        ),
        EnvSpec(
            env_id="fo_envs/VacuumGripperGrasp-v0",
            entry_point="fo_envs.envs.vacuum.env:VacuumGripperGraspEnv",
            max_episode_steps=120,  # 1.2 s (carry in 0.54 s, then hold) at 10 ms
            paper="vacuum-gripper-polypus-minimum-vacuum-force (Maggi, Mantriota & Reina 2022)",
            scenario="vacuum",
        ),
        EnvSpec(
            env_id="fo_envs/CableFailureRecovery-v0",
            entry_point="fo_envs.envs.cdpr.env:CableFailureRecoveryEnv",
            max_episode_steps=8000,  # 4 s at dt_c = 0.5 ms (cable 1 breaks at 0.25 s)
            paper="cdpr-cable-failure-emergency-nmpc (Boumann & Bruckmann 2022)",
            scenario="cdpr",
        ),
        EnvSpec(
            env_id="fo_envs/CableAnkleRehab-v0",
            entry_point="fo_envs.envs.ankle.env:CableAnkleRehabEnv",
            max_episode_steps=1000,  # 0 to -40 deg in 8 s, held 2 s, at 100 Hz
            paper="cableankle-rehabilitation-control (Venkata Sai Prathyush, Ceccarelli & Russo 2022)",
            scenario="ankle",
        ),
    ]
}


def register_all() -> None:
    for spec in ENVS.values():
        if spec.env_id not in registry:
            # gym.make_vec(id, num_envs=N) builds the native vector env (fo_envs.core.vector)
            register(id=spec.env_id, entry_point=spec.entry_point, max_episode_steps=None,
                     kwargs=dict(spec.kwargs), vector_entry_point=partial(_vector_env, spec.entry_point))


def _vector_env(entry_point: str, **kwargs):
    """``fo_envs.core.vector.make_vector_env``, imported on first use (``import fo_envs`` stays light)."""
    from fo_envs.core.vector import make_vector_env

    return make_vector_env(entry_point, **kwargs)


def env_spec(env_id: str) -> EnvSpec:
    if env_id not in ENVS:
        raise ValueError(f"unknown env id {env_id!r}; valid: {', '.join(ENVS)}")
    return ENVS[env_id]
