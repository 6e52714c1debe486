"""Typed config fields that carry their own meaning and valid values: the one place each key's range is stated.

A config class (the learners' `MADDPGConfig`, `DQNConfig`, `PGConfig`, and `config.TrainConfig`) declares each
field with `field(default, help=..., range=..., choices=...)`; `check` tests plain values against those
declarations (before anything is built), `validate` an instance (its `__post_init__`), and `--help`
(`jaxmarl_pe.usage`) prints each key's `help` and valid values from the same metadata. Every error is one line
naming the key, the bad value and what is valid. This module imports nothing of the package, so that the
algorithms and the drivers can both use it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Collection, Mapping


@dataclasses.dataclass(frozen=True)
class Range:
    """Valid values of one numeric key: `kind` int or float, finite, within [low, high] (`low_open` /
    `high_open` exclude an end; an infinite end is always excluded). Bools are not numbers here."""

    kind: type
    low: float
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def contains(self, value) -> bool:
        """Whether `value` has the kind and lies in the interval."""
        accepted = (int, float) if self.kind is float else int  # an int literal is a valid float
        if isinstance(value, bool) or not isinstance(value, accepted) or not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def __str__(self) -> str:
        def end(x):
            return "inf" if math.isinf(x) else (str(int(x)) if self.kind is int else f"{x:g}")

        left = "(" if self.low_open or math.isinf(self.low) else "["
        right = ")" if self.high_open or math.isinf(self.high) else "]"
        noun = "an integer" if self.kind is int else "a number"
        return f"{noun} in {left}{end(self.low)}, {end(self.high)}{right}"


def count(low: int = 1, high: float = math.inf) -> Range:
    """An integer in [low, high] (a size, a count, a period)."""
    return Range(int, low, high)


POSITIVE = Range(float, 0.0, low_open=True)  # a rate, a bound, a scale
NON_NEGATIVE = Range(float, 0.0)  # a weight that 0 switches off
UNIT = Range(float, 0.0, 1.0)  # a probability, a discount, a mixing weight
RATE = Range(float, 0.0, 1.0, low_open=True)  # a fraction that must move something: (0, 1]
NULLABLE = (None,)  # the choices of a field whose null (None) means "as another key" (with a range)


def field(
    default=dataclasses.MISSING,
    *,
    help: str,
    range: Range | None = None,
    choices: Collection | Callable[[], Collection] | None = None,
):
    """A dataclass field whose metadata holds its `help` (the meaning `--help` prints), its valid `range` (a
    `Range`) and/or its valid `choices` (a collection, or a function returning one when the choices are known
    only later, e.g. registered algorithms). A field with both accepts a choice or a number in the range (as
    `devices`: 'auto' or a count; with choices `NULLABLE`, null or a number, null leaving the value to another
    key). Without `default` the field is required."""
    return dataclasses.field(default=default, metadata={"help": help, "range": range, "choices": choices})


def choices_of(f: dataclasses.Field) -> tuple | None:
    """The valid choices of a field (its function called, when it has one), or None."""
    choices = f.metadata.get("choices")
    return tuple(choices() if callable(choices) else choices) if choices is not None else None


def valid_text(f: dataclasses.Field) -> str:
    """What a field accepts, as `--help` and the errors write it: "a | b", "a number in (0, inf)", both, or ""."""
    choices, valid = choices_of(f), f.metadata.get("range")
    shown = [("null" if c is None else str(c)) for c in choices or ()]
    parts = ([" | ".join(shown)] if choices else []) + ([str(valid)] if valid else [])
    return " or ".join(parts)


def ranges(cls, prefix: str = "") -> dict[str, Range]:
    """{prefix + field name: Range} of the fields of config class `cls` that declare a range."""
    return {prefix + f.name: f.metadata["range"] for f in dataclasses.fields(cls) if f.metadata.get("range")}


def check(cls, values: Mapping, prefix: str = "") -> None:
    """Check the plain `values` {field name: value} against config class `cls`'s declared choices and ranges
    (and that a `bool` field holds a bool); names `values` lacks are not checked. ValueError, one line naming
    `prefix + name`, the value and what is valid."""
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        value, choices, valid = values[f.name], choices_of(f), f.metadata.get("range")
        if value is None and None in (choices or ()):
            continue  # null, where it is a choice (`NULLABLE`: a team's learning rate left to the shared one)
        if f.type in ("bool", bool) and not isinstance(value, bool):
            raise ValueError(f"{prefix}{f.name}={value!r} must be of type bool")
        if choices is not None and valid is None and value not in choices:
            raise ValueError(f"{prefix}{f.name}={value!r} is not one of {choices}")
        if valid is not None and str(f.type).startswith("tuple"):  # a tuple of numbers (the widths): each one
            if not isinstance(value, tuple) or not value or not all(valid.contains(v) for v in value):
                raise ValueError(f"{prefix}{f.name}={value!r} must be a non-empty tuple, each item {valid}")
        elif valid is not None and not valid.contains(value) and not (choices and value in choices):
            if choices:
                listed = " or ".join("null" if c is None else repr(c) for c in choices)
                raise ValueError(f"{prefix}{f.name}={value!r} must be {listed} or {valid}")
            raise ValueError(f"{prefix}{f.name}={value!r} must be {valid}")


def validate(instance, prefix: str = "") -> None:
    """`check` every field of a config dataclass instance (what its `__post_init__` calls)."""
    check(type(instance), {f.name: getattr(instance, f.name) for f in dataclasses.fields(instance)}, prefix)
