"""Input validation shared by envs and controllers: errors that say what is valid."""

from __future__ import annotations

import math


def check_choice(name: str, value, valid) -> str:
    """Raise a ValueError naming the valid choices if ``value`` is not one of them."""
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(repr, valid))}")
    return value


def _real(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None


def check_positive(name: str, value, unit: str = "") -> float:
    """``value`` as a float if it is finite and > 0, else a ValueError naming ``name``.

    For time steps, durations and gains that divide: zero, negative, NaN and inf are refused
    before anything divides by them (a ZeroDivisionError or OverflowError from deep inside a
    model names neither the keyword nor what is valid)."""
    v = _real(name, value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be finite and > 0{' ' + unit if unit else ''}, got {value!r}")
    return v


def check_nonnegative(name: str, value, unit: str = "") -> float:
    """``value`` as a float if it is finite and >= 0, else a ValueError naming ``name``."""
    v = _real(name, value)
    if not (math.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be finite and >= 0{' ' + unit if unit else ''}, got {value!r}")
    return v


def check_time_steps(control_dt, physics_dt) -> tuple[float, float, int]:
    """(control_dt, physics_dt, substeps): both finite and > 0 s, control_dt a whole multiple of
    physics_dt. Envs call it first, before their model or controller uses either step."""
    c = check_positive("control_dt", control_dt, "s")
    p = check_positive("physics_dt", physics_dt, "s")
    ratio = c / p
    if not math.isfinite(ratio) or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(f"control_dt ({control_dt} s) must be a whole multiple (>= 1) of "
                         f"physics_dt ({physics_dt} s)")
    return c, p, int(round(ratio))


def check_agent_actions(actions, live) -> None:
    """A PettingZoo parallel step's ``actions`` must name exactly the live agents.

    A missing live agent and an unknown (or already departed) name are the same mistake:
    both raise a ValueError naming the agents given, the live agents and the difference."""
    if not hasattr(actions, "keys"):
        raise ValueError(f"actions must be a dict {{agent: action}} for the live agents {list(live)}, "
                         f"got {type(actions).__name__}")
    given, expected = set(actions), set(live)
    if given != expected:
        missing, unknown = sorted(expected - given), sorted(given - expected, key=str)
        raise ValueError(
            f"actions must name exactly the live agents {list(live)}; got {sorted(given, key=str)}"
            + (f"; missing: {missing}" if missing else "")
            + (f"; not live (unknown or departed): {unknown}" if unknown else ""))
