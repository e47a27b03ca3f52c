"""Reading a formulation: TOML (with ``extends``) → a validated, pure-data :class:`Formulation`.

This is the bottom layer's loader (``docs/architecture.md``): it parses and checks, and
builds nothing numerical. The world, the target and the planners are built from its
result in one place above, :mod:`mpctrack.sim.build` (whose ``load_formulation`` is the
public entry point). Every problem is one :class:`FormulationError` (file, field, reason).

Inheritance: a formulation may say ``extends = "<shipped name or relative path>"``. The
parent's tables are merged under the child's (the child wins key by key, arrays are
replaced whole), except ``name``, which is never inherited. Chains are followed up to
:data:`MAX_EXTENDS` files deep and cycles are refused; errors name the chain of files.
"""

from __future__ import annotations

import difflib
import json
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from mpctrack.problem.config import FormulationError, join
from mpctrack.problem.schema import Formulation, content_hash, validate

__all__ = ["read_formulation", "loads_formulation", "formulation_from_dict",
           "formulation_dir", "find_formulation", "shipped_names", "content_hash", "merge_tables"]

MAX_DEPTH = 32  # tables / arrays nested deeper than this are refused (choice: the schema needs 6)
MAX_EXTENDS = 8  # files in one extends chain (choice: the shipped ones use 2)


def formulation_dir() -> Path:
    """The formulations shipped with the package (top-level ``formulations/`` of the
    repository, installed as the package data ``mpctrack.formulations``)."""
    return Path(str(resources.files("mpctrack.formulations")))


def find_formulation(name_or_path: str) -> Path:
    """A path as given, else a shipped formulation by name (with or without ``.toml``)."""
    p = Path(name_or_path)
    if p.exists() or p.suffix == ".toml" and "/" in name_or_path:
        return p
    stem = p.name.removesuffix(".toml")
    shipped = formulation_dir() / f"{stem}.toml"
    return shipped if shipped.exists() else p


def shipped_names() -> list[str]:
    """The names of the shipped formulations (``mpctrack list``)."""
    return sorted(p.stem for p in formulation_dir().glob("*.toml"))


def _read_toml(path: Path, file: str) -> dict[str, Any]:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise FormulationError(file, "<file>", "no such file") from None
    except IsADirectoryError:
        raise FormulationError(file, "<file>", "is a directory, not a formulation file") from None
    except OSError as err:
        raise FormulationError(file, "<file>", f"cannot read: {err.strerror or err}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise FormulationError(file, "<file>", "not UTF-8 text (binary file?)") from None
    return _parse(text, file)


def _parse(text: str, file: str) -> dict[str, Any]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise FormulationError(file, "<toml>", f"invalid TOML: {err}") from None
    except RecursionError:
        raise FormulationError(file, "<toml>", "invalid TOML: nested too deeply") from None
    _check_depth(data, file)
    return data


def _check_depth(data: Any, file: str) -> None:
    """Refuse nesting deeper than any schema needs (free tables such as target.options
    would otherwise carry it into recursive code, e.g. the content hash)."""
    stack = [(data, "", 0)]
    while stack:
        node, where, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise FormulationError(file, where, f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(node, dict):
            stack.extend((v, join(where, str(k)), depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, f"{where}[{i}]", depth + 1) for i, v in enumerate(node))


def merge_tables(parent: Mapping[str, Any], child: Mapping[str, Any]) -> dict[str, Any]:
    """``parent`` overlaid with ``child``: tables merge key by key (child wins), every other
    value — arrays included — is replaced whole."""
    out = dict(parent)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_tables(out[key], value)
        else:
            out[key] = value
    return out


def _resolve_extends(data: dict[str, Any], path: Path, chain: tuple[str, ...]
                     ) -> dict[str, Any]:
    """Follow ``extends`` from the file ``path`` (already read into ``data``)."""
    if "extends" not in data:
        return data
    where = " -> ".join(chain)
    ref = data.pop("extends")
    if not isinstance(ref, str) or not ref:
        raise FormulationError(where, "extends", "expected the name or relative path of a "
                                                 "formulation")
    local = path.parent / ref
    parent = local if local.suffix == ".toml" and local.exists() else find_formulation(ref)
    if not parent.exists():
        raise FormulationError(where, "extends", f"no formulation {ref!r} (neither a shipped "
                                                 "name nor a path relative to this file)")
    key = str(parent.resolve())
    if key in {str(Path(c).resolve()) for c in chain}:
        raise FormulationError(f"{where} -> {parent}", "extends", "cycle of extends")
    if len(chain) >= MAX_EXTENDS:
        raise FormulationError(where, "extends", f"more than {MAX_EXTENDS} files in the chain")
    pdata = _resolve_extends(_read_toml(parent, f"{where} -> {parent}"), parent,
                             (*chain, str(parent)))
    pdata.pop("name", None)  # a name is the file's own, never inherited
    return merge_tables(pdata, data)


def read_formulation(path: str | Path) -> Formulation:
    """Read and validate a formulation file into pure data (no world built);
    raises :class:`FormulationError`."""
    path = Path(path)
    file = str(path)
    if not path.exists() and "/" not in file:
        near = difflib.get_close_matches(path.name.removesuffix(".toml"), shipped_names(), n=3)
        if near:
            raise FormulationError(file, "<file>", "no such file or shipped formulation; did "
                                                   f"you mean {' or '.join(map(repr, near))}?")
    data = _resolve_extends(_read_toml(path, file), path, (file,))
    return validate(data, file, default_name=path.stem)


def loads_formulation(text: str, name: str = "formulation") -> Formulation:
    """A formulation from TOML text (pure data); errors name the file ``<string>``.
    A relative ``extends`` is resolved from the current directory."""
    data = _parse(text, "<string>")
    return validate(_resolve_extends(data, Path.cwd() / "<string>", ("<string>",)),
                    "<string>", default_name=name)


def formulation_from_dict(data: Mapping[str, Any], name: str = "formulation") -> Formulation:
    """A formulation from a dict shaped like the TOML file (pure data); errors name the file
    ``<dict>``. ``formulation_from_dict(f.to_dict()) == f``."""
    if not isinstance(data, Mapping):
        raise FormulationError("<dict>", "<top level>", f"expected a mapping, got "
                                                         f"{type(data).__name__}")
    plain = json.loads(json.dumps(data, default=_json_default))
    _check_depth(plain, "<dict>")
    return validate(_resolve_extends(plain, Path.cwd() / "<dict>", ("<dict>",)), "<dict>",
                    default_name=name)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, tuple | list):
        return list(obj)
    if isinstance(obj, Mapping):
        return dict(obj)
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return obj.tolist()
    raise FormulationError("<dict>", "<value>", f"not TOML-like data: {type(obj).__name__}")
