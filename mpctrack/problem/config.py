"""Frozen dataclasses from TOML tables, validated field by field.

One small reader turns a parsed TOML table into a frozen dataclass, checking every key
against the dataclass's type hints and field metadata. Every failure is one
:class:`FormulationError` naming the file, the dotted field and the reason, so that the
command line can print ``mpctrack: error: <file>: <field>: <reason>`` and exit 2.

Field metadata understood here:

* ``angle=True`` — the TOML key is ``<name>_deg`` in degrees; the dataclass holds radians
  (docs/architecture.md conventions: SI units, radians internally, ``_deg`` keys in degrees);
* ``key="..."`` — a TOML key different from the field name;
* ``gt``, ``ge``, ``lt``, ``le`` — numeric bounds, in the TOML's units, applied to a scalar
  or to every number of a tuple;
* ``min_len`` — the least length of a tuple;
* ``doc`` — one line for ``mpctrack list``, ``mpctrack schema`` and error messages;
* ``internal=True`` — set by the loader, never read from TOML.

Every option field of the project is declared with :func:`option`, the one helper.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
import types
import typing
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Literal, TypeVar, Union, get_args, get_origin

T = TypeVar("T")


def option(doc: str, default: Any = dataclasses.MISSING, *,
           default_factory: Any = dataclasses.MISSING, init: bool = True,
           compare: bool = True, repr: bool = True, **meta: Any) -> Any:  # noqa: A002
    """A documented configuration field: ``x: float = option("what x is, unit", gt=0,
    default=1.0)``. ``meta`` holds the bounds and flags listed in the module docstring;
    :func:`build` checks them and :func:`describe` prints them."""
    return dataclasses.field(default=default, default_factory=default_factory, init=init,
                             compare=compare, repr=repr, metadata={"doc": doc, **meta})


class FormulationError(Exception):
    """A bad formulation: ``file``, dotted ``field`` and human ``reason``."""

    def __init__(self, file: str, field: str, reason: str) -> None:
        super().__init__(f"{file}: {field}: {reason}")
        self.file, self.field, self.reason = file, field, reason

    def __reduce__(self) -> tuple[Any, tuple[str, str, str], dict[str, Any]]:
        """Rebuilt from its fields (and any notes): it crosses process-pool and Dask
        workers, where ``Exception``'s own pickling (one message argument) fails."""
        return type(self), (self.file, self.field, self.reason), dict(self.__dict__)


class ConfigValueError(ValueError):
    """Raised by a config dataclass's ``__post_init__`` or a factory: ``field`` is relative
    to the table being checked, unless ``absolute`` (a dotted path from the file's top)."""

    def __init__(self, field: str, reason: str, absolute: bool = False) -> None:
        super().__init__(f"{field}: {reason}")
        self.field, self.reason, self.absolute = field, reason, absolute

    def __reduce__(self) -> tuple[Any, tuple[str, str, bool], dict[str, Any]]:
        """Rebuilt from its fields, like :class:`FormulationError`."""
        return type(self), (self.field, self.reason, self.absolute), dict(self.__dict__)


def error_field(prefix: str, err: ConfigValueError) -> str:
    """The dotted field a :class:`ConfigValueError` names, seen from the file's top."""
    return err.field if err.absolute else join(prefix, err.field)


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def key_text(key: str) -> str:
    """A TOML key as a field name: bare when TOML allows, else quoted with every
    non-ASCII or control character escaped, so that a message stays on one line."""
    return key if _BARE_KEY.fullmatch(key) else json.dumps(key)


def join(prefix: str, key: str) -> str:
    """Dotted field name ``prefix.key`` (``key`` quoted when not a bare key)."""
    key = key_text(key)
    return f"{prefix}.{key}" if prefix else key


def toml_key(f: dataclasses.Field) -> str:
    """The TOML key a dataclass field is read from."""
    if "key" in f.metadata:
        return f.metadata["key"]
    return f"{f.name}_deg" if f.metadata.get("angle") else f.name


def _typename(value: Any) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(value), type(value).__name__)


MAX_ABS = 1e12  # no real-valued quantity is larger; its squares and products stay finite


def _check_number(value: float, meta: Mapping[str, Any], file: str, path: str) -> None:
    if not math.isfinite(value):
        raise FormulationError(file, path, f"must be a finite number, got {value}")
    for key, ok, word in (("gt", lambda a, b: a > b, ">"), ("ge", lambda a, b: a >= b, ">="),
                          ("lt", lambda a, b: a < b, "<"), ("le", lambda a, b: a <= b, "<=")):
        if key in meta and not ok(value, meta[key]):
            raise FormulationError(file, path, f"must be {word} {meta[key]}, got {value}")


def convert(tp: Any, value: Any, file: str, path: str, meta: Mapping[str, Any] = {}) -> Any:  # noqa: B006
    """Convert a TOML value to type ``tp`` or raise :class:`FormulationError`."""
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if len(options) == 1:
            return convert(options[0], value, file, path, meta)
        raise TypeError(f"unsupported union {tp}")  # pragma: no cover - schema bug
    if tp is Any:
        return value
    if isinstance(tp, type) and hasattr(tp, "__from_toml__"):
        return tp.__from_toml__(value, file, path)  # a type that validates its own table
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise FormulationError(file, path, f"expected a number, got {_typename(value)}")
        try:
            value = float(value)
        except OverflowError:
            raise FormulationError(file, path, "number too large") from None
        if math.isfinite(value) and abs(value) > MAX_ABS:  # inf, nan: _check_number
            raise FormulationError(file, path, f"number too large (|x| <= {MAX_ABS:g}), "
                                               f"got {value:g}")
        _check_number(value, meta, file, path)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise FormulationError(file, path, f"expected an integer, got {_typename(value)}")
        if abs(value) > 2**53:
            raise FormulationError(file, path, "integer too large")
        _check_number(float(value), meta, file, path)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise FormulationError(file, path, f"expected true or false, got {_typename(value)}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise FormulationError(file, path, f"expected a string, got {_typename(value)}")
        return value
    if origin is Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise FormulationError(file, path, f"must be one of {', '.join(map(repr, allowed))}, "
                                               f"got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise FormulationError(file, path, f"expected an array, got {_typename(value)}")
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) < meta.get("min_len", 0):
                raise FormulationError(file, path, f"needs at least {meta['min_len']} entries, "
                                                   f"got {len(value)}")
            return tuple(convert(args[0], v, file, f"{path}[{i}]", meta)
                         for i, v in enumerate(value))
        if len(value) != len(args):
            raise FormulationError(file, path, f"expected {len(args)} entries, got {len(value)}")
        return tuple(convert(a, v, file, f"{path}[{i}]", meta)
                     for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin in (dict, Mapping, typing.Mapping) or tp in (dict, Mapping):
        if not isinstance(value, dict):
            raise FormulationError(file, path, f"expected a table, got {_typename(value)}")
        return MappingProxyType(dict(value))
    if dataclasses.is_dataclass(tp):
        return build(tp, value, file, path)
    raise TypeError(f"unsupported config type {tp!r}")  # pragma: no cover - schema bug


def build(cls: type[T], data: Any, file: str, prefix: str = "") -> T:
    """Build the frozen dataclass ``cls`` from the TOML table ``data``."""
    if not isinstance(data, dict):
        raise FormulationError(file, prefix or "<top level>",
                               f"expected a table, got {_typename(data)}")
    hints = typing.get_type_hints(cls)
    known = {toml_key(f): f for f in dataclasses.fields(cls)
             if f.init and not f.metadata.get("internal")}
    for key in data:
        if key not in known:
            choices = ", ".join(sorted(known))
            near = difflib.get_close_matches(str(key), list(known), n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise FormulationError(file, join(prefix, str(key)),
                                   f"unknown key ({hint}known keys: {choices})")
    kwargs: dict[str, Any] = {}
    for key, f in known.items():
        path = join(prefix, key)
        if key in data:
            value = convert(hints[f.name], data[key], file, path, f.metadata)
            if f.metadata.get("angle"):
                value = math.radians(value)
            kwargs[f.name] = value
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise FormulationError(file, path, "missing required field")
    try:
        return cls(**kwargs)
    except ConfigValueError as err:
        raise FormulationError(file, error_field(prefix, err), err.reason) from None


@dataclasses.dataclass(frozen=True)
class FieldDoc:
    """One row of the schema reference: a TOML key with its type, default, bounds, unit
    and doc (``mpctrack schema``, ``docs/formulation.md``)."""

    key: str
    type: str
    default: str
    bounds: str
    unit: str
    doc: str


_UNIT = re.compile(r",\s*(m/s²|m/s|m|s|Hz|pixels|rad|%)(?=$|[\s;)(])")


def _type_text(tp: Any) -> str:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        return " | ".join(_type_text(a) for a in args) + " (optional)"
    if origin is Literal:
        return " | ".join(repr(a) for a in get_args(tp))
    if origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_type_text(args[0])}"
        return "[" + ", ".join(_type_text(a) for a in args) + "]"
    if origin in (dict, Mapping, typing.Mapping) or tp in (dict, Mapping):
        return "table"
    if dataclasses.is_dataclass(tp):
        return "table"
    if hasattr(tp, "__toml_type__"):
        return tp.__toml_type__
    return {float: "float", int: "integer", bool: "boolean", str: "string"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def _default_text(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
        if f.metadata.get("angle") and isinstance(value, float):
            value = round(math.degrees(value), 10)
        return "(none)" if value is None else repr(value)
    if f.default_factory is not dataclasses.MISSING:
        return "(table)"
    return "(required)"


def describe(cls: type, prefix: str = "") -> list[FieldDoc]:
    """The schema reference of a config dataclass, nested tables flattened to dotted keys:
    the one source of ``mpctrack schema`` and ``docs/formulation.md``."""
    hints = typing.get_type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        if not f.init or f.metadata.get("internal"):
            continue
        key = join(prefix, toml_key(f))
        tp = hints[f.name]
        bounds = " ".join(f"{op} {f.metadata[k]}" for k, op in
                          (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")) if k in f.metadata)
        if "min_len" in f.metadata:
            bounds = (bounds + f" at least {f.metadata['min_len']} entries").strip()
        doc = f.metadata.get("doc", "")
        if f.metadata.get("angle"):
            unit = "deg/s" if "per second" in doc else "deg"
        else:
            m = _UNIT.search(doc)
            unit = m.group(1) if m else ""
        rows.append(FieldDoc(key, _type_text(tp), _default_text(f), bounds, unit, doc))
        inner = [a for a in (get_args(tp) or (tp,)) if dataclasses.is_dataclass(a)]
        if inner and get_origin(tp) is not tuple:
            rows += describe(inner[0], key)
    return rows


def to_plain(obj: Any) -> Any:
    """A config dataclass as plain JSON-able data (radians stay radians)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, Mapping):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, tuple | list):
        return [to_plain(v) for v in obj]
    return obj
