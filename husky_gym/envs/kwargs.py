"""Env keyword arguments given on a command line as ``name=value`` pairs (train.py,
evaluate.py ``--env-kwargs``)."""

from __future__ import annotations

import ast
from typing import Any


def parse_env_kwargs(items: list[str], flag: str = "--env-kwargs") -> dict[str, Any]:
    """``name=value`` pairs as a dict; values are Python literals (numbers, tuples, strings),
    a bare word is a string (``action_mode=wrench``). ValueError naming ``flag`` for an entry
    that is not ``name=value``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"{flag} entries must look like name=value, got {item!r}")
        try:
            out[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key] = text
    return out
