# SPDX-License-Identifier: Apache-2.0
"""ROS 2 parameters as railslip declares and reads them: one :class:`ParamSpec` per parameter and
the parameter-file reader, shared by every node's table and by the offline loaders.

A node's parameters are one tuple of :class:`ParamSpec` (name, default, unit, meaning, range):
that table drives the node's declarations and descriptors (:mod:`railslip_msgs_py.ros.parameters`),
the validation of values from files and of live updates (:func:`validate`) and the docs table
(:func:`markdown_table`, shown in docs/parameters.md).

Parameter files are read as rcl reads them (checked against rclpy 7.1.6 in
tests/dds/test_namespaced_parameters.py):

- a top-level key names the node(s) a ``ros__parameters`` section is for: ``/**`` (every node),
  ``/**/railslip_controller`` (that name in any namespace), ``railslip_controller`` or
  ``/railslip_controller`` (that name in the root namespace only), ``/bogie1/railslip_controller``
  (that namespace), with ``/*`` for one namespace token and ``/**`` for any number of them; the
  key is matched against the node's fully qualified name as a whole. Anything else in a token
  (``railslip_*``) is an error, as rcl refuses the file.
- every matching section applies, in the order its key first appears in the files; a key that
  appears again (in the same or a later file) updates its first section. Later values win.
- groups nest (``gains: {k: 400.0}`` is ``gains.k``).

A section may name a base file with ``base_params_file`` (see :data:`BASE_PARAMS_FILE`): its
values come first and the file's own values override them; a relative name is looked up in the
package's config folder. The nodes do the same (they take the base file's values as their
defaults), so an overlay alone is a complete file for ``--params-file``.
"""

from __future__ import annotations

import math
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

BASE_PARAMS_FILE = "base_params_file"
_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class ParamSpec:
    """One parameter. ``lo``/``hi`` bound numbers (and each entry of an array), inclusive;
    ``lo_open`` makes the lower bound strict. ``read_only`` ones are fixed once the node runs."""

    name: str
    default: Any
    unit: str
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    read_only: bool = False
    choices: tuple[str, ...] = ()
    variable_length: bool = False  # arrays: any length >= 1 instead of the default's
    element_type: type = float  # arrays: float (numbers) or str

    def validate(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable, or None."""
        if self.choices:
            if value not in self.choices:
                return f"{self.name} must be one of {', '.join(self.choices)}; got {value!r}"
            return None
        if isinstance(self.default, bool):
            return None if isinstance(value, bool) else f"{self.name} must be true or false; got {value!r}"
        if isinstance(self.default, str):
            if isinstance(value, str) and (value or not self.default):  # "" only where it is the default
                return None
            return f"{self.name} must be a non-empty string"
        if isinstance(self.default, int) and not (isinstance(value, int) and not isinstance(value, bool)):
            return f"{self.name} must be an integer; got {value!r}"
        if isinstance(self.default, tuple):
            if self.variable_length:
                if not isinstance(value, (list, tuple)) or (len(value) == 0 and len(self.default) > 0):
                    return f"{self.name} must be a non-empty list of numbers; got {value!r}"
            elif not isinstance(value, (list, tuple)) or len(value) != len(self.default):
                return f"{self.name} must be a list of {len(self.default)} numbers; got {value!r}"
            items = list(value)
            if self.element_type is str:
                bad = [item for item in items if not (isinstance(item, str) and item)]
                return f"{self.name} must be a list of non-empty strings; got {bad!r}" if bad else None
        else:
            items = [value]
        for item in items:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                return f"{self.name} must be a number; got {item!r}"
            if not math.isfinite(item):
                return f"{self.name} must be finite; got {item!r}"
            unit = "" if self.unit == "-" else f" {self.unit}"  # "-": dimensionless, not a unit to print
            if self.lo is not None and (item <= self.lo if self.lo_open else item < self.lo):
                return f"{self.name} must be {'>' if self.lo_open else '>='} {self.lo:g}{unit}; got {item!r}"
            if self.hi is not None and item > self.hi:
                return f"{self.name} must be <= {self.hi:g}{unit}; got {item!r}"
        return None


def param(name, default, unit, description, lo=None, hi=None, lo_open=False, read_only=False, choices=(),
          variable_length=False, element_type=float) -> ParamSpec:
    """A :class:`ParamSpec` with positional shorthand (the tables read as one line per parameter)."""
    return ParamSpec(name, default, unit, description, lo, hi, lo_open, read_only, tuple(choices),
                     variable_length, element_type)


def validate(specs: tuple[ParamSpec, ...] | dict[str, ParamSpec], values: dict[str, Any],
             check: Callable[[ParamSpec, Any], str | None] = ParamSpec.validate) -> list[str]:
    """Why values are not acceptable to a table (unknown names, types, ranges); empty when valid.
    ``check(spec, value)`` gives the reason for one known name (default: :meth:`ParamSpec.validate`;
    the gateways pass their own string/list rules)."""
    by_name = specs if isinstance(specs, dict) else {s.name: s for s in specs}
    reasons = []
    for name, value in values.items():
        spec = by_name.get(name)
        if spec is None:
            reasons.append(f"unknown parameter {name!r}")
            continue
        why = check(spec, value)
        if why:
            reasons.append(why)
    return reasons


def defaults(specs: tuple[ParamSpec, ...]) -> dict[str, Any]:
    return {spec.name: spec.default for spec in specs}


def range_text(s: ParamSpec) -> str:
    """The range column of the docs table."""
    if s.choices:
        return "one of: " + ", ".join(s.choices)
    lo = "" if s.lo is None else (f"> {s.lo:g}" if s.lo_open else f">= {s.lo:g}")
    if isinstance(s.default, (bool, str)):
        lo = ""
    hi = "" if s.hi is None else f"<= {s.hi:g}"
    rng = ", ".join(x for x in (lo, hi) if x) or "any"
    if s.variable_length:
        rng = (rng + ", " if rng != "any" else "") + "any length"
    return rng


def markdown_table(specs: tuple[ParamSpec, ...], name_of=None, name_header: str = "name") -> str:
    """A node's parameter table in markdown (docs/parameters.md shows one per node); ``name_of``
    (spec -> str) shows another name than the parameter's (a command-line flag)."""
    rows = [f"| {name_header} | default | unit | range | meaning |", "|---|---|---|---|---|"]
    for s in specs:
        default = list(s.default) if isinstance(s.default, tuple) else s.default
        if isinstance(default, bool):
            default = str(default).lower()
        ro = " (read-only)" if s.read_only else ""
        name = s.name if name_of is None else name_of(s)
        rows.append(f"| `{name}` | {default} | {s.unit} | {range_text(s)} | {s.description}{ro} |")
    return "\n".join(rows)


# -- parameter files, as rcl reads them ------------------------------------------------------------

def flatten_params(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{gains: {k: 1}}`` -> ``{"gains.k": 1}``; lists become tuples."""
    flat = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten_params(value, name + "."))
        else:
            flat[name] = tuple(value) if isinstance(value, list) else value
    return flat


def fully_qualified_name(node: str, namespace: str = "/") -> str:
    """``/ns/node`` from a node name and a namespace (``/`` or ``/a/b``)."""
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{node}"


def node_key_matches(key: str, fqn: str) -> bool:
    """Whether a parameter file's top-level ``key`` applies to the node ``fqn`` (``/ns/name``),
    as rcl decides it: a leading ``/`` is implied, ``*`` is one token, ``**`` any number."""
    tokens = key.lstrip("/").split("/")
    if any(t not in ("*", "**") and not _TOKEN.match(t) for t in tokens):
        raise ValueError(f"parameter file key {key!r}: a node name token is a name, '*' or '**'")
    pattern = "".join(r"(/\w+)*" if t == "**" else r"(/\w+)" if t == "*" else "/" + re.escape(t) for t in tokens)
    return re.fullmatch(pattern, fqn) is not None


_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(path: Path, what: str, error: type[ValueError] = ValueError) -> Any:
    """The document in a YAML file; an unreadable file or bad YAML raises ``error`` saying which
    (``cannot read <what> <path>: ...`` / ``<path> is not valid YAML: ...``), the cause chained."""
    try:  # libyaml's loader when PyYAML has it (a sweep reads its files once per case: ~5x faster)
        return yaml.load(Path(path).read_text(), Loader=_SAFE_LOADER)
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror}") from exc
    except yaml.YAMLError as exc:
        raise error(f"{path} is not valid YAML: {exc}") from exc


def _sections(path: Path) -> dict[str, dict[str, Any]]:
    doc = read_yaml(path, "parameter file")
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: a parameter file is a mapping of node names to 'ros__parameters:'")
    sections = {}
    for key, section in doc.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ValueError(f"{path}: section {key!r} has no 'ros__parameters:'")
        sections[str(key)] = flatten_params(section["ros__parameters"] or {})
    return sections


# thread id -> the files read_params_files read in that thread while a caller records them, each with its
# (st_mtime_ns, st_size) taken before it was read (the sweep's parse-once cache stamps every file a result came
# from: a stamp taken after the read could be an edit's, made meanwhile, and keep the value from before it for
# ever; a plain dict, as sweep._TASK_READ)
READ_FILES: dict[int, list[tuple[str, tuple[int, int] | None]]] = {}


def read_params_files(*paths: str | Path, node: str, namespace: str = "/",
                      base_dir: str | Path | None = None, _seen: frozenset = frozenset()) -> dict[str, Any]:
    """The values the files give the node ``node`` in ``namespace`` (flat names), as rcl merges
    them (module docstring), with a section's ``base_params_file`` read first (relative names
    in ``base_dir``). ValueError says which file is wrong and why; a file with no section for
    the node is an error (a typo in the key would otherwise leave every value at its default)."""
    fqn = fully_qualified_name(node, namespace)
    entries: dict[str, dict[str, Any]] = {}
    recording = READ_FILES.get(threading.get_ident()) if READ_FILES else None
    for path in paths:
        path = Path(path)
        if recording is not None:
            try:
                st = os.stat(path)
                recording.append((os.path.abspath(path), (st.st_mtime_ns, st.st_size)))
            except OSError:  # reading it fails below, saying why
                recording.append((os.path.abspath(path), None))
        matched = False
        for key, values in _sections(path).items():
            try:
                matches = node_key_matches(key, fqn)
            except ValueError as exc:
                raise ValueError(f"{path}: {exc}") from None
            entries.setdefault(key, {}).update(values)
            matched = matched or matches
        if not matched:
            raise ValueError(f"{path} has no section for {fqn} (use '/**:' or '/**/{node}:' "
                             f"with 'ros__parameters:')")
    merged: dict[str, Any] = {}
    for key, values in entries.items():
        if node_key_matches(key, fqn):
            merged.update(values)
    base = merged.get(BASE_PARAMS_FILE)
    if base:
        base_path = Path(base)
        if not base_path.is_absolute() and base_dir is not None:
            base_path = Path(base_dir) / base_path
        seen = _seen | {Path(p).resolve() for p in paths}
        if base_path.resolve() in seen:
            return merged  # the base was given as a file too (base + overlay, as with --params-file)
        below = read_params_files(base_path, node=node, namespace=namespace, base_dir=base_dir, _seen=seen)
        return {**below, **merged}
    return merged
