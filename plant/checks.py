"""Strict checking of the plant's settings tables (PlantConfig, Disturbance).

Every field has a kind (float, int or bool, from its annotation) and a closed or half-open range.
A float field takes an int or a float, never a bool or a string; an int field takes an int, never a
bool or a float; a bool field takes only a bool. All problems of one table are collected and raised
together as one ConfigError, so a user fixes a file in one go.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields

import numpy as np


class ConfigError(ValueError):
    """Invalid settings; `.errors` lists every problem (each names the field, the value and the
    allowed range), so a caller can merge the lists of several tables."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        if len(self.errors) == 1:
            msg = self.errors[0]
        else:
            msg = f"{len(self.errors)} invalid settings:\n  " + "\n  ".join(self.errors)
        super().__init__(msg)


@dataclass(frozen=True)
class Range:
    """Allowed values lo .. hi; lo_open excludes lo (e.g. a mass > 0)."""
    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = False

    def text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        lo, hi = (f"{x}" if isinstance(x, int) else f"{x:g}" for x in (self.lo, self.hi))
        return f"{'(' if self.lo_open else '['}{lo}, {hi}]{u}"

    def holds(self, v) -> bool:
        return (v > self.lo if self.lo_open else v >= self.lo) and v <= self.hi


def _kind(annotation) -> str:
    return annotation if isinstance(annotation, str) else annotation.__name__


def _is_bool(v) -> bool:
    return isinstance(v, (bool, np.bool_))


def check_value(table: str, name: str, kind: str, v, rng: Range | None) -> str | None:
    """The problem with one value, or None."""
    where = f"{table}.{name} = {v!r}"
    if kind == "bool":
        if not _is_bool(v):
            return f"{where} is invalid; allowed: true or false"
        return None
    if kind == "int":
        ok = isinstance(v, numbers.Integral) and not _is_bool(v)
        what = "an integer"
    else:
        ok = isinstance(v, numbers.Real) and not _is_bool(v) and math.isfinite(v)
        what = "a finite number"
    if not ok:
        return f"{where} is invalid; allowed: {what} in {rng.text() if rng else '(any)'}"
    if rng is not None and not rng.holds(v):
        return f"{where} is out of range; allowed: {rng.text()}"
    return None


def check_fields(obj, table: str, ranges: dict) -> list[str]:
    """Problems of every field of the dataclass instance `obj` (kinds from the annotations)."""
    errors = []
    for f in fields(obj):
        e = check_value(table, f.name, _kind(f.type), getattr(obj, f.name), ranges.get(f.name))
        if e:
            errors.append(e)
    return errors


def split_known(cls, table: str, d) -> tuple[dict, list[str]]:
    """The entries of d that are fields of cls, and an error for each unknown one."""
    if not isinstance(d, dict):
        return {}, [f"{table}: settings must be a table of name = value, got {type(d).__name__}"]
    names = [f.name for f in fields(cls)]
    errors = [f"unknown {table} parameter {k!r}; allowed: {', '.join(names)}"
              for k in d if k not in names]
    return {k: v for k, v in d.items() if k in names}, errors
