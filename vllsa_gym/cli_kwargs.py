"""``--env-kwarg NAME=VALUE`` options of the CLI (``vllsa train``, ``vllsa bench``, ``vllsa reproduce``)."""

from __future__ import annotations

import ast


def parse_env_kwargs(items: list[str] | None, flag: str = "--env-kwarg") -> dict:
    """``NAME=VALUE`` strings (VALUE a Python literal, else a string) as a dict.

    Raises:
        ValueError: an item without ``=`` or with a name that is not an identifier (the message names it).
    """
    result = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep or not name.isidentifier():
            raise ValueError(f"{flag} {item!r} is not valid; valid: NAME=VALUE, e.g. energy_weight=0.005")
        try:
            result[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            result[name] = value
    return result
