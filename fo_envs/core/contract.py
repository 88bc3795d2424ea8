"""The scenario contract: a scenario's keyword parameters and observation entries, declared as data.

A scenario on the contract (issue 15) declares, on its class, a table of ``Param`` (every keyword
argument: type, default, unit, allowed values, one-line meaning) and a table of ``ObsField``
(every observation entry: name, unit, scale, meaning). Everything else comes from those tables:
the constructor's signature, the validation of keywords and reset options (``check_keywords``),
``EzPickle``, the observation vector and its scale, and the Markdown tables of the docstring and
of the docs page (``arguments_table``, ``observation_table``). See docs/adding_a_scenario.md.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from fo_envs.core.validation import check_choice

#: ``Param.shape``: a scalar, or one value per actuator (``command_names``), as a scalar or a sequence
PER_ACTUATOR = "per actuator"
#: a ``Param.default`` the scenario must set (shared keywords whose default differs per scenario)
REQUIRED = dataclasses.MISSING


@dataclass(frozen=True)
class Param:
    """One keyword argument: what it is, what is allowed, and what it means.

    ``type`` is ``float`` (a finite real; ints are accepted, bools and strings are not), ``int``
    (a whole number, not a bool), ``bool`` or ``str``. ``shape`` is None (a scalar), ``n`` (a
    sequence of exactly n values) or ``PER_ACTUATOR`` (a scalar or one value per actuator). The
    bounds ``gt``, ``ge``, ``lt``, ``le``, ``ne`` hold for every value; ``choices`` lists the only
    values allowed; ``optional`` allows None (``meaning`` says what None does). A tuple of types
    (e.g. ``(int, str)``) takes only ``choices``, each of one of those types (no bools). Any other
    class (e.g. ``collections.abc.Callable``, ``Mapping``) takes any instance of it, as given; the
    scenario's ``_scenario_check`` checks its content."""

    name: str
    type: type
    default: Any
    meaning: str
    unit: str = ""
    choices: tuple | None = None
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    ne: float | None = None
    shape: int | str | None = None
    optional: bool = False
    #: with ``shape`` n: one value is also accepted, the same on each of the n (e.g. an isotropic
    #: stiffness); the env broadcasts it
    broadcast: bool = False

    def replace(self, **changes) -> Param:
        """This parameter with some fields changed (a scenario's default for a shared keyword)."""
        return dataclasses.replace(self, **changes)

    # ---- what is allowed, in words (error messages and the Arguments table) -----------------
    def _each(self) -> str:
        """What each value must be: the choices, or the type and bounds (no unit, shape or None)."""
        if self.choices is not None:
            return ", ".join(map(repr, self.choices))
        if self.type is float or self.type is int:
            bounds = [f"{op} {_num(v)}" for op, v in ((">", self.gt), (">=", self.ge), ("<", self.lt),
                                                      ("<=", self.le), ("!=", self.ne)) if v is not None]
            return " and ".join(["a whole number" if self.type is int else "finite", *bounds])
        return {bool: "True or False", str: "any string"}.get(self.type) or f"a {self.type.__name__}"

    def _shape_text(self) -> str:
        if self.shape == PER_ACTUATOR:
            return ", one value or one per actuator"
        if self.shape is not None:
            return f", one value or {self.shape} values" if self.broadcast else f", {self.shape} values"
        return ""

    def allowed(self) -> str:
        """What is allowed, without the unit (the Arguments table has a Unit column)."""
        return self._each() + self._shape_text() + (", or None" if self.optional else "")

    def _unit(self) -> str:
        """The unit, for numbers (a class type's unit, e.g. a Mapping of angles, is its content's)."""
        return self.unit if self.type in (float, int) else ""

    def _requirement(self, shape_text: str) -> str:
        """``_each()`` with the unit where it reads: after a bound ("> 0 s"), else after the
        shape ("finite, 3 values in deg"); then ``shape_text``; then "or None"."""
        each, unit = self._each(), self._unit()
        if unit and each[-1:].isdigit():
            each, unit = f"{each} {unit}", ""
        return each + shape_text + (f" in {unit}" if unit else "") + (", or None" if self.optional else "")

    def _count_requirement(self, n: int, lead: str) -> str:
        """"3 values each finite in deg", "3 values or one, each finite and > 0 N m" (``lead`` ""
        or "a sequence of ")."""
        each, unit = self._each(), self._unit()
        each = f"{each} {unit}" if unit and each[-1:].isdigit() else (f"{each} in {unit}" if unit else each)
        either = (" or one," if lead == "" else " or one value,") if self._broadcasts() else ""
        return f"{lead}{n} values{either} each {each}" + (", or None" if self.optional else "")

    def _broadcasts(self) -> bool:
        return self.shape == PER_ACTUATOR or self.broadcast

    def type_name(self) -> str:
        base = (" | ".join(t.__name__ for t in self.type) if isinstance(self.type, tuple)
                else self.type.__name__)
        if self.shape == PER_ACTUATOR:
            base = f"{base} | tuple[{base}, ...]"
        elif self.shape is not None:
            base = (f"{base} | " if self.broadcast else "") + f"tuple[{', '.join([base] * self.shape)}]"
        return base + (" | None" if self.optional else "")

    # ---- the check --------------------------------------------------------------------
    def check(self, value, n_actuators: int = 1):
        """``value`` as the env uses it (floats for reals, a tuple for a sequence), or a
        ``TypeError`` (wrong type) or ``ValueError`` (wrong value) naming this keyword, the value
        and what is allowed."""
        if value is None and self.optional:
            return None
        if self.shape is None:
            return self._check_one(value, value)
        n = n_actuators if self.shape == PER_ACTUATOR else self.shape
        if self._broadcasts() and np.ndim(value) == 0 and not isinstance(value, str):
            return self._check_one(value, value)
        if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
            raise TypeError(self._message(value, self._count_requirement(n, "a sequence of "),
                                          wrong_type=value))
        if len(value) != n:
            got = f"{len(value)} value" + ("" if len(value) == 1 else "s")
            raise ValueError(f"{self.name} must be {self._count_requirement(n, '')}, got {value!r} ({got})")
        return tuple(self._check_one(v, value, n) for v in value)

    def _check_one(self, v, whole, n: int = 0):
        """One value ``v``; ``whole`` is what the user gave: ``v`` itself, or the sequence of n it is in."""
        in_sequence = v is not whole
        # a scalar given where one value may stand for all is judged alone: "> 0", not "3 values"
        requirement = self._requirement(self._shape_text() if in_sequence else "")
        if self.type is int and self.choices is None:  # "a whole number and >= 0" says the type
            type_requirement = requirement
        else:  # "finite and > 0 s" does not say "a number"
            type_requirement = ("a whole number, " if self.type is int
                                else "a real number, " if self.type is float else "") + requirement
        if isinstance(self.type, tuple):  # a choice among values of several types: 1-4 or "random"
            kinds = tuple(k for t in self.type for k in ((int, np.integer) if t is int else (t,)))
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, kinds):
                raise TypeError(self._message(whole, type_requirement, wrong_type=v))
            return check_choice(self.name, v, self.choices)
        if self.type not in (bool, str, int, float):  # an object: a callable, a mapping...
            if not isinstance(v, self.type):
                raise TypeError(self._message(whole, type_requirement, wrong_type=v))
            return v
        if self.type is bool:
            if not isinstance(v, (bool, np.bool_)):
                raise TypeError(self._message(whole, type_requirement, wrong_type=v))
            return bool(v)
        if self.type is str:
            if not isinstance(v, str):
                raise TypeError(self._message(whole, type_requirement, wrong_type=v))
            return check_choice(self.name, v, self.choices) if self.choices is not None else v
        number = (int, np.integer) if self.type is int else (int, float, np.integer, np.floating)
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, number):
            raise TypeError(self._message(whole, type_requirement, wrong_type=v))
        if self.choices is not None:
            return check_choice(self.name, v, self.choices)
        x = int(v) if self.type is int else float(v)
        ok = (math.isfinite(x)
              and (self.gt is None or x > self.gt) and (self.ge is None or x >= self.ge)
              and (self.lt is None or x < self.lt) and (self.le is None or x <= self.le)
              and (self.ne is None or x != self.ne))
        if not ok:
            raise ValueError(self._message(whole, requirement))
        return x

    _NO_TYPE = object()

    def _message(self, value, requirement: str, wrong_type=_NO_TYPE) -> str:
        """"<name> must be <requirement>, got <value as given>", once each; a wrong type adds the
        type given ("(str)"; in a sequence, which entry: "('a' is a str)")."""
        text = f"{self.name} must be {requirement}, got {value!r}"
        if wrong_type is self._NO_TYPE:
            return text
        kind = type(wrong_type).__name__
        return text + (f" ({kind})" if wrong_type is value else f" ({wrong_type!r} is a {kind})")


def _num(v: float) -> str:
    return f"{v:g}"


@dataclass(frozen=True)
class ObsField:
    """One observation entry: ``name`` (``env.obs_names``), the ``unit`` of its raw value, the
    ``scale`` it is divided by (a key of the scenario's ``ScenarioSetup.obs_scales``, written as
    it reads in the docs: ``"theta_s"``, ``"wn theta_s"``, ``"1"``), and its ``meaning``."""

    name: str
    unit: str
    scale: str
    meaning: str


@dataclass(frozen=True)
class ScenarioSetup:
    """What a scenario's ``_scenario_build`` hands the base: the MuJoCo model and data, the episode
    length, the actuators' scales and limit (resolved: no None left but ``command_limit``), and the
    value of each observation scale named in its ``ObsField`` table."""

    model: Any
    data: Any
    n_steps: int
    residual_scale: Any
    command_scale: Any
    command_limit: Any
    obs_scales: Mapping[str, float]
    metrics_every_substep: bool = False


class Keywords(Mapping):
    """The validated keyword arguments (defaults filled in), read-only, by name or attribute."""

    def __init__(self, values: dict[str, Any]):
        object.__setattr__(self, "_values", dict(values))

    def __getitem__(self, key):
        return self._values[key]

    def __getattr__(self, key):
        try:  # through __dict__: copy and pickle build the object without __init__
            return self.__dict__["_values"][key]
        except KeyError:
            raise AttributeError(key) from None

    def __setattr__(self, key, value):
        raise AttributeError("Keywords are read-only")

    def __iter__(self):
        return iter(self._values)

    def __len__(self):
        return len(self._values)

    def __repr__(self):
        return f"Keywords({self._values!r})"


class UnknownOptionWarning(UserWarning):
    """A PettingZoo env's ``reset(options=...)`` ignored a key it does not declare (see
    ``check_keywords(unknown="warn")``). ``warnings.simplefilter("error", UnknownOptionWarning)``
    makes it an error again."""


def check_keywords(params: tuple[Param, ...], given: Mapping, *, owner: str, n_actuators: int = 1,
                   what: str = "keyword argument", unknown: str = "raise") -> Keywords:
    """Every parameter's value (``given`` or its default), each checked by its ``Param``.

    An unknown name raises a ``TypeError`` naming it, its closest valid spelling and every valid
    name (Python's own message for an unknown keyword names neither). With ``unknown="warn"`` (the
    PettingZoo envs' reset options: PettingZoo's API lets ``reset`` be given options an env does not
    know, and its ``parallel_api_test`` passes one) it is ignored with an ``UnknownOptionWarning``
    saying the same; the declared ones are still checked."""
    check_choice("unknown", unknown, ("raise", "warn"))
    by_name = {p.name: p for p in params}
    for name in (k for k in given if k not in by_name):
        hint = difflib.get_close_matches(name, by_name, n=1)
        text = (f"{owner} {'got' if unknown == 'raise' else 'ignores'} an unknown {what} {name!r}"
                + (f" (did you mean {hint[0]!r}?)" if hint else "")
                + f"; valid: {', '.join(by_name) or 'none'}")
        if unknown == "raise":
            raise TypeError(text)
        warnings.warn(text, UnknownOptionWarning, stacklevel=3)
    return Keywords({p.name: p.check(given[p.name], n_actuators) if p.name in given else p.default
                     for p in params})


# ---- Markdown tables (the docstring's and the docs page's) -----------------------------------
def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def arguments_table(params: tuple[Param, ...]) -> str:
    """Gymnasium's Arguments table (Parameter | Type | Default | Unit | Allowed | Description)."""
    rows = ["| Parameter | Type | Default | Unit | Allowed | Description |", "|---|---|---|---|---|---|"]
    for p in params:
        rows.append("| " + " | ".join(_cell(c) for c in (
            f"`{p.name}`", f"`{p.type_name()}`", f"`{p.default!r}`", p.unit, p.allowed(), p.meaning)) + " |")
    return "\n".join(rows)


def observation_table(fields: tuple[ObsField, ...]) -> str:
    """The Observation Space table (i | name | meaning | unit | divided by)."""
    rows = ["| i | name | meaning | unit | divided by |", "|---|---|---|---|---|"]
    for i, f in enumerate(fields):
        cells = (i, f"`{f.name}`", f.meaning, f.unit, f.scale)
        rows.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(rows)


def fill_docstring(doc: str | None, tables: Mapping[str, str]) -> str | None:
    """``doc`` with each marker line (e.g. ``[[ARGUMENTS]]``) replaced by its table, indented as
    the marker is (so ``inspect.cleandoc`` and ``help()`` show it as written)."""
    if not doc:
        return doc
    lines = []
    for line in doc.splitlines():
        key = line.strip()
        if key in tables:
            indent = line[: len(line) - len(line.lstrip())]
            lines.extend(indent + row for row in tables[key].splitlines())
        else:
            lines.append(line)
    return "\n".join(lines)
