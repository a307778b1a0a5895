"""Config keys declared once: default, type, bounds and a one-line doc, checked in one place.

A :class:`Key` describes one config key; a :class:`Schema` is an ordered set of them and generates
everything the env needs from it: the defaults (:meth:`Schema.defaults`), the documentation
(:meth:`Schema.docs`, :meth:`Schema.markdown`) and the validation (:meth:`Schema.validate`), which
refuses unknown keys, wrong types and out-of-bounds values with a ``ValueError`` naming the key,
and normalizes what it accepts (numpy scalars become ``int`` / ``float``, sequences tuples of
floats). Every numeric key has finite bounds, so no config value can make a step, an episode or a
render take unbounded time or memory.

The vehicle's keys are declared on :class:`envs.vehicle.VehicleParams`'s fields (as ``Key``
metadata), the env's own in :mod:`envs.config`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any, Callable, Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

#: The kinds of value a key takes.
KINDS = ("float", "int", "bool", "choice", "floats", "fractions", "any")


@dataclass(frozen=True)
class Key:
    """One config key.

    Attributes:
        name: the key.
        default: its default value.
        doc: one line: what it means, with its unit.
        kind: ``"float"`` (a real number), ``"int"``, ``"bool"``, ``"choice"`` (one of ``choices``),
            ``"floats"`` (a flat sequence of reals, increasing when ``increasing``), ``"fractions"``
            (``length`` reals in [0, 1]) or ``"any"`` (checked elsewhere, e.g. the track).
        lo, hi: bounds of a number (or of each entry of a sequence); ``lo_open`` / ``hi_open``
            exclude them.
        optional: ``None`` is also accepted.
        choices: the valid values of a ``"choice"`` key.
        length: a ``"floats"`` key's maximum number of entries; a ``"fractions"`` key's exact count.
        increasing: a ``"floats"`` key's entries must increase strictly.
    """

    name: str
    default: Any
    doc: str
    kind: str = "float"
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = False
    hi_open: bool = False
    optional: bool = False
    choices: Tuple[Any, ...] = ()
    length: int = 0
    increasing: bool = False
    #: how errors name the key (default ``config['<name>']``)
    label: str = ""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Key {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if self.kind in ("float", "int", "floats") and (self.lo is None or self.hi is None):
            raise ValueError(f"Key {self.name!r}: a numeric key needs finite bounds lo and hi")

    # -- documentation ---------------------------------------------------------------------------
    def bounds_text(self) -> str:
        """The accepted values, e.g. ``"(0, 150]"``, ``"'kinematic' | 'dynamic'"``."""
        if self.kind == "bool":
            text = "a bool (True or False)"
        elif self.kind == "choice":
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        elif self.kind == "fractions":
            text = f"{self.length} numbers in [0, 1]"
        elif self.kind == "any":
            text = "see doc"
        else:
            interval = f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"
            if self.kind == "floats":
                text = (f"a flat sequence of 1 to {self.length} numbers in {interval}"
                        + (", increasing" if self.increasing else ""))
            else:
                text = ("an integer in " if self.kind == "int" else "a number in ") + interval
        return text + (" or None" if self.optional else "")

    # -- validation -----------------------------------------------------------------------------
    def _fail(self, value: Any, what: str) -> ValueError:
        return ValueError(f"{self.label or f'config[{self.name!r}]'} must be {what}, got {value!r}")

    def _number(self, value: Any, what: str, whole: Any = None) -> float:
        """``value`` as a float within the bounds; the error shows ``whole`` (the key's value) if given."""
        shown = value if whole is None else whole
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, Real):
            raise self._fail(shown, what)
        try:
            f = float(value)
        except OverflowError:
            raise self._fail(shown, what) from None
        if not math.isfinite(f):
            raise self._fail(shown, what)
        lo_bad = f <= self.lo if self.lo_open else f < self.lo
        hi_bad = f >= self.hi if self.hi_open else f > self.hi
        if lo_bad or hi_bad:
            raise self._fail(shown, what)
        return f

    def check(self, value: Any) -> Any:
        """The normalized value; ``ValueError`` naming the key and the accepted values if it is bad."""
        if value is None and self.optional:
            return None
        what = self.bounds_text()
        kind = self.kind
        if kind == "float":
            return self._number(value, what)
        if kind == "int":
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral):
                raise self._fail(value, what)
            self._number(value, what)
            return int(value)
        if kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise self._fail(value, what)
            return bool(value)
        if kind == "choice":
            if not isinstance(value, str) or value not in self.choices:
                raise self._fail(value, what)
            return value
        if kind in ("floats", "fractions"):
            if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
                raise self._fail(value, what)
            if isinstance(value, np.ndarray) and value.ndim != 1:
                raise self._fail(value, what)
            entries = list(value)
            if kind == "fractions":
                if len(entries) != self.length:
                    raise self._fail(value, what)
                out = []
                for v in entries:
                    if isinstance(v, (bool, np.bool_)) or not isinstance(v, Real) or not 0.0 <= float(v) <= 1.0:
                        raise self._fail(value, what)
                    out.append(float(v))
                return tuple(out)
            if not 1 <= len(entries) <= self.length:
                raise self._fail(value, what)
            out = tuple(self._number(v, what, value) for v in entries)
            if self.increasing and any(b <= a for a, b in zip(out, out[1:])):
                raise self._fail(value, what)
            return out
        return value  # "any": the owner checks it


class Schema:
    """An ordered set of :class:`Key` s: defaults, docs and validation generated from one list."""

    def __init__(self, keys: Iterable[Key],
                 checks: Sequence[Callable[[Dict[str, Any]], None]] = ()) -> None:
        self.keys: Dict[str, Key] = {}
        for key in keys:
            if key.name in self.keys:
                raise ValueError(f"config key {key.name!r} declared twice")
            self.keys[key.name] = key
        #: cross-key checks, each ``f(config)`` raising ``ValueError``
        self.checks = tuple(checks)

    def __contains__(self, name: object) -> bool:
        return name in self.keys

    def __iter__(self):
        return iter(self.keys.values())

    def names(self) -> list:
        return list(self.keys)

    def defaults(self) -> Dict[str, Any]:
        """A fresh dict of every key's default."""
        return {k.name: k.default for k in self.keys.values()}

    def docs(self) -> Dict[str, str]:
        """Every key's one-line doc, with its accepted values."""
        return {k.name: f"{k.doc} [{k.bounds_text()}]" for k in self.keys.values()}

    def markdown(self) -> str:
        """A Markdown table of the keys: name, default, accepted values, meaning."""
        rows = ["| key | default | accepted | meaning |", "|---|---|---|---|"]
        for k in self.keys.values():
            rows.append(f"| `{k.name}` | `{k.default!r}` | {k.bounds_text()} | {k.doc} |")
        return "\n".join(rows)

    def check_names(self, config: Mapping[str, Any]) -> None:
        """``ValueError`` listing the valid keys if ``config`` has an unknown one."""
        unknown = sorted(str(k) for k in config if k not in self.keys)
        if unknown:
            raise ValueError(f"unknown config key(s) {unknown}; valid keys: {', '.join(self.keys)}")

    def validate(self, config: Mapping[str, Any]) -> Dict[str, Any]:
        """A checked, normalized copy of a complete ``config``; ``ValueError`` naming the bad key."""
        self.check_names(config)
        missing = [k for k in self.keys if k not in config]
        if missing:
            raise ValueError(f"config lacks key(s) {missing}")
        out = {name: key.check(config[name]) for name, key in self.keys.items()}
        for check in self.checks:
            check(out)
        return out
