"""The scenario contract (issue 15) over every env on it: every declared keyword refuses every bad
value kind with a message naming it; reset options likewise; EzPickle from the given keywords; the
hook order; the worked example of docs/adding_a_scenario.md, run from the page itself."""

import copy
import math
import pickle
import re
import sys
import types
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest

from fo_envs.core.contract import PER_ACTUATOR, Param, arguments_table, observation_table
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.registry import ENVS

DOC = Path(__file__).resolve().parents[2] / "docs" / "adding_a_scenario.md"


def _example_module():
    """The python block of docs/adding_a_scenario.md, executed as a module (the page is its source)."""
    code = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    mod = sys.modules["adding_a_scenario_example"] = types.ModuleType("adding_a_scenario_example")  # pickles
    exec(compile(code, str(DOC), "exec"), mod.__dict__)
    return mod


EXAMPLE = _example_module()
#: every env class on the contract: the registered ones (all of them), and the docs' example
CONTRACT_ENVS = [s.env_class for s in ENVS.values()] + [EXAMPLE.PendulumPDEnv]


def bad_values(p: Param, n_actuators: int):
    """(kind, value) pairs ``p`` must refuse: wrong types, non-finite, out of bounds, wrong length."""
    out = [("none", None)] if not p.optional else []
    if p.type is bool:
        return out + [("string", "yes"), ("int", 1), ("float", 0.0)]
    if p.type is str or p.choices is not None:
        return out + [("not a choice", "no-such-choice" if p.type is str else 10**6),
                      ("wrong type", 3.5 if p.type is str else "0")]
    out += [("string", "1"), ("bool", True), ("nan", math.nan), ("inf", math.inf), ("-inf", -math.inf)]
    if p.type is int:
        out.append(("fractional", 1.5))
    for bound, value in (("gt", p.gt), ("ge", p.ge)):
        if value is not None:
            out.append((f"below {bound}", value - 1.0 if bound == "ge" else value))
    if p.lt is not None:
        out.append(("at lt", p.lt))
    if p.le is not None:
        out.append(("above le", p.le + 1.0))
    if p.ne is not None:
        out.append(("at ne", p.ne))
    if p.shape is not None:
        n = n_actuators if p.shape == PER_ACTUATOR else p.shape
        ok = p.gt + 1.0 if p.gt is not None else (p.ge if p.ge is not None else 1.0)
        out += [("too long", [ok] * (n + 1)), ("mapping", {"a": ok})]
        if p.shape != PER_ACTUATOR and not p.broadcast:  # broadcast: one value is valid
            out.append(("scalar", ok))
        out = [(k, [v] * n if k in ("nan", "inf", "-inf") else v) for k, v in out]  # inside a sequence too
    return out


def _cases(table):
    for cls in CONTRACT_ENVS:
        for p in getattr(cls, table):
            for kind, value in bad_values(p, len(cls.command_names)):
                yield pytest.param(cls, p.name, value, id=f"{cls.__name__}-{p.name}-{kind}")


@pytest.mark.parametrize(("cls", "name", "value"), list(_cases("params")))
def test_every_declared_keyword_refuses_every_bad_value_naming_it(cls, name, value):
    with pytest.raises((TypeError, ValueError)) as err:
        cls(**{name: value})
    assert name in str(err.value), str(err.value)


@pytest.mark.parametrize(("cls", "name", "value"), list(_cases("reset_options")))
def test_every_declared_reset_option_refuses_every_bad_value_naming_it(cls, name, value):
    env = cls()
    with pytest.raises((TypeError, ValueError)) as err:
        env.reset(seed=0, options={name: value})
    assert name in str(err.value), str(err.value)


@pytest.mark.parametrize("cls", CONTRACT_ENVS, ids=lambda c: c.__name__)
def test_unknown_keyword_and_option_are_refused_with_the_valid_names(cls):
    first = cls.params[1].name
    with pytest.raises(TypeError, match=rf"unknown keyword argument '{first}x' \(did you mean '{first}'\?\)"):
        cls(**{first + "x": 1.0})
    with pytest.raises(TypeError, match="unknown reset option 'no_such_option'"):
        cls().reset(seed=0, options={"no_such_option": 1})


@pytest.mark.parametrize("cls", CONTRACT_ENVS, ids=lambda c: c.__name__)
def test_declarations_make_the_signature_docstring_and_spaces(cls):
    import inspect

    sig = inspect.signature(cls)
    assert [(n, q.default) for n, q in sig.parameters.items()] == [(p.name, p.default) for p in cls.params]
    assert all(q.kind is inspect.Parameter.KEYWORD_ONLY for q in sig.parameters.values())
    doc = inspect.getdoc(cls)
    assert arguments_table(cls.params) in doc and observation_table(cls.obs_fields) in doc
    assert "[[" not in doc
    env = cls()
    assert env.obs_names == tuple(f.name for f in cls.obs_fields)
    assert env.observation_space.shape == (len(cls.obs_fields),)
    assert env.action_space.shape == (len(cls.command_names),)
    assert set(env.keywords) == {p.name for p in cls.params}
    obs, _ = env.reset(seed=0)
    assert set(env._scenario_obs_values()) == set(env.obs_names)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("cls", CONTRACT_ENVS, ids=lambda c: c.__name__)
def test_ezpickle_gets_the_keywords_as_given(cls):
    name, value = cls.params[0].name, cls.params[0].choices[-1]
    env = cls(**{name: value}, control_dt=cls().control_dt)
    assert env._ezpickle_args == () and env._ezpickle_kwargs == {name: value, "control_dt": env.control_dt}
    clone = pickle.loads(pickle.dumps(env))
    assert clone.keywords == env.keywords == copy.deepcopy(env).keywords


def test_control_dt_must_be_a_whole_multiple_of_physics_dt():
    with pytest.raises(ValueError, match="whole multiple"):
        EXAMPLE.PendulumPDEnv(control_dt=0.01, physics_dt=0.003)
    with pytest.raises(ValueError, match="duration"):
        EXAMPLE.PendulumPDEnv(duration=0.001)


def test_a_declaration_that_refuses_its_own_default_is_an_error_at_class_creation():
    with pytest.raises(ValueError, match="kp must be finite and >= 0"):
        type("Broken", (EXAMPLE.PendulumPDEnv,), {"scenario_params": (
            Param("kp", float, -1.0, "gain", ge=0), *EXAMPLE.PendulumPDEnv.scenario_params[1:])})
    with pytest.raises(TypeError, match="must give control_dt a default"):
        type("NoClock", (EXAMPLE.PendulumPDEnv,), {"scenario_params": ()})


def test_the_worked_example_holds_its_target_and_reset_option_applies():
    env = EXAMPLE.PendulumPDEnv()
    obs, _ = env.reset(seed=0, options={"theta0": 0.2})
    assert obs[0] == pytest.approx(0.5 - 0.2)
    total, n = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(1))
        total, n = total + r, n + 1
        if term or trunc:
            break
    assert trunc and not term and n == 200 and not info["diverged"]
    # PD with gravity: a steady error remains (m g l_c sin(theta) / kp), small against the start's 0.3 rad
    assert 0 < abs(info["metrics"]["e_max"]) and abs(obs[0]) < 0.15
    env.reset(seed=0)
    assert env.mj_data.qpos[0] == 0.0  # the option's default


HOOKS = ("_scenario_check", "_scenario_build", "_scenario_sample_task", "_scenario_reset",
         "_scenario_classical_command", "_scenario_obs_values", "_scenario_record",
         "_scenario_reward_terms", "_scenario_terminated", "_scenario_cost_terms", "_scenario_info",
         "_scenario_metrics")


def test_the_base_calls_the_hooks_in_the_documented_order():
    calls = []

    def spy(name):
        def hook(self, *args):
            calls.append(name)
            if name == "_scenario_sample_task":
                return {}
            return getattr(EXAMPLE.PendulumPDEnv, name)(self, *args)
        return hook

    Spy = type("Spy", (EXAMPLE.PendulumPDEnv,), {h: spy(h) for h in HOOKS})
    env = Spy(task="benchmark", duration=0.02)
    assert calls == ["_scenario_check", "_scenario_build"]
    calls.clear()
    env.reset(seed=0)
    assert calls == ["_scenario_sample_task", "_scenario_reset", "_scenario_classical_command",
                     "_scenario_obs_values"]
    calls.clear()
    env.step(np.zeros(1))
    step = ["_scenario_record", "_scenario_classical_command", "_scenario_reward_terms",
            "_scenario_terminated", "_scenario_obs_values", "_scenario_cost_terms", "_scenario_info"]
    assert calls == step
    calls.clear()
    env.step(np.zeros(1))
    assert calls == [*step, "_scenario_metrics"]


def test_every_registered_env_is_on_the_contract_and_the_old_path_is_gone():
    """All 8 envs declare their keywords and build through ControlledEnv.__init__ (none writes its
    own); the old ``_setup``/``_scenario_observation`` path no longer exists; a class that declares
    nothing is refused."""
    for spec in ENVS.values():
        cls = spec.env_class
        assert cls.params and cls.controllers and cls.obs_fields, cls.__name__
        assert "__init__" not in vars(cls), f"{cls.__name__} writes its own __init__"
        assert spec.controllers == cls.controllers and spec.default_controller == cls.default_controller
    assert not hasattr(ControlledEnv, "_setup") and not hasattr(ControlledEnv, "_scenario_observation")
    assert ControlledEnv.params == ()
    with pytest.raises(TypeError, match="declares no controllers"):
        ControlledEnv()


@pytest.mark.parametrize("param, value, error, message", [
    # a wrong length: the count first, then what each value must be, the value as given and its length
    (Param("base_angles_deg", float, (0.0, 120.0, 240.0), "angles", unit="deg", shape=3), (240, 120),
     ValueError, "base_angles_deg must be 3 values each finite in deg, got (240, 120) (2 values)"),
    (Param("start", float, (0.0, 0.0), "start", unit="m", shape=2), (0.1, 0.5, 0.2),
     ValueError, "start must be 2 values each finite in m, got (0.1, 0.5, 0.2) (3 values)"),
    (Param("k", float, 1.0, "k", unit="N/m", gt=0, shape=3, broadcast=True), (1.0,),
     ValueError, "k must be 3 values or one, each finite and > 0 N/m, got (1.0,) (1 value)"),
    # a bad value in a sequence: what each must be, the shape, the unit where it reads
    (Param("base_angles_deg", float, (0.0, 120.0, 240.0), "angles", unit="deg", shape=3), (math.nan, 1, 2),
     ValueError, "base_angles_deg must be finite, 3 values in deg, got (nan, 1, 2)"),
    (Param("window", float, (0.0, 1.0), "window", unit="s", ge=0, shape=2, optional=True), (-0.1, 0.1),
     ValueError, "window must be finite and >= 0 s, 2 values, or None, got (-0.1, 0.1)"),
    # a wrong type: which entry, and its type
    (Param("base_angles_deg", float, (0.0, 120.0, 240.0), "angles", unit="deg", shape=3), ("a", 1, 2),
     TypeError, "base_angles_deg must be a real number, finite, 3 values in deg, got ('a', 1, 2) "
                "('a' is a str)"),
    (Param("k", float, 1.0, "k", unit="N/m", gt=0, shape=3, broadcast=True), "1",
     TypeError, "k must be a sequence of 3 values or one value, each finite and > 0 N/m, got '1' (str)"),
    # scalars
    (Param("duration", float, 1.0, "length", unit="s", gt=0), math.nan,
     ValueError, "duration must be finite and > 0 s, got nan"),
    (Param("duration", float, 1.0, "length", unit="s", gt=0), "1",
     TypeError, "duration must be a real number, finite and > 0 s, got '1' (str)"),
    (Param("offset", float, 0.0, "offset", unit="m"), math.inf,
     ValueError, "offset must be finite in m, got inf"),
    (Param("delay", int, 0, "delay", ge=0), 1.5,
     TypeError, "delay must be a whole number and >= 0, got 1.5 (float)"),
    (Param("flag", bool, False, "flag"), 1, TypeError, "flag must be True or False, got 1 (int)"),
    (Param("cable", (int, str), 1, "cable", choices=(1, 2, "random")), True,
     TypeError, "cable must be 1, 2, 'random', got True (bool)"),
    (Param("limits", Mapping, None, "limits", unit="deg", optional=True), [(0, 1)],  # no unit on a class
     TypeError, "limits must be a Mapping, or None, got [(0, 1)] (list)"),
])
def test_messages_read_keyword_requirement_and_value_once_each(param, value, error, message):
    """The one validation path's messages, exact: "<keyword> must be <what is allowed>, got <value as
    given>" (with the type for a wrong type), each part once (no "3 values (..., 3 values); got 2 deg")."""
    with pytest.raises(error) as err:
        param.check(value)
    assert str(err.value) == message


def test_a_broadcast_sequence_takes_one_value_or_exactly_n():
    k = Param("k", float, None, "stiffness", unit="N/m", gt=0, shape=3, broadcast=True, optional=True)
    assert k.check(2) == 2.0 and k.check((1, 2, 3)) == (1.0, 2.0, 3.0) and k.check(None) is None
    assert k.allowed() == "finite and > 0, one value or 3 values, or None"
    assert k.type_name() == "float | tuple[float, float, float] | None"
    for bad, error in ((0.0, ValueError), ((1.0, 2.0), ValueError), ("1", TypeError),
                       ((1.0, 0.0, 1.0), ValueError)):
        with pytest.raises(error, match="k must be"):
            k.check(bad)
    with pytest.raises(TypeError, match="a sequence of 3 values"):  # without broadcast a scalar is refused
        k.replace(broadcast=False).check(2.0)
