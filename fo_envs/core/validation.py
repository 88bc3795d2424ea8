"""Input validation shared by envs and controllers: errors that say what is valid."""

from __future__ import annotations


def check_choice(name: str, value, valid) -> str:
    """Raise a ValueError naming the valid choices if ``value`` is not one of them."""
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(map(repr, valid))}")
    return value
