# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Bounded reading of user files: text, YAML and JSON with size, depth and type limits.

Every file a user hands the package (a scenario, an abstraction, a plan, a
bag's ``metadata.yaml``) is read through this module, so that a hostile or
damaged file is refused in one line instead of exhausting memory, the stack or
the patience of the user:

- :func:`read_text` reads a *regular* file of at most ``limit`` bytes (a
  directory, a FIFO or ``/dev/zero`` is refused before it is opened) and
  decodes it as UTF-8 (a leading BOM is dropped); Latin-1, UTF-16 and binary
  files are refused, and so is any NUL character.
- :func:`parse_yaml` loads YAML with the YAML 1.2 core schema (``true``/``false``,
  ``null``, decimal, ``0o`` and ``0x`` integers, floats such as ``1e-3`` and
  ``.inf``; everything else is text, so ``yes``, ``1:30`` or an unquoted date
  stay text and are refused where a number belongs). It refuses duplicate
  keys, keys that are not text, explicit tags other than the core ones
  (``!!binary``, ``!!set``, ``!!timestamp``, ``!!omap``, ``!!python/...``, ``!custom``),
  nesting deeper than ``max_depth`` and documents whose expansion through
  aliases exceeds ``max_nodes`` nodes (the "billion laughs" bomb), and
  recursive aliases.
- :func:`parse_json` refuses duplicate keys, ``NaN``/``Infinity`` and numbers
  that overflow to infinity, integers of more than 19 digits, and nesting
  deeper than ``max_depth``.
- :func:`number_array` turns nested lists into a float array only when every
  leaf is a real number (``"1.5"``, ``true`` and ``null`` are refused, unlike
  ``numpy.asarray(..., dtype=float)``), all finite and rectangular.

Each function takes the package error class to raise (``ScenarioError``,
``AbstractionError``, ``BagError``...), so that the message names the file and
the caller's exception type is kept. PyYAML is used for the grammar; the
checks are hooks into its composer and constructor (PyYAML has no switch for
any of them).
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

from .errors import NcsLtlError

KiB, MiB = 1 << 10, 1 << 20

#: Largest scenario file (a scenario is a few KiB; 32 regions of 64 facets in 6-D fit in well under this).
MAX_SCENARIO_BYTES = 1 * MiB
#: Largest abstraction file (the paper's example is 0.8 MiB).
MAX_ABSTRACTION_BYTES = 128 * MiB
#: Largest plan file, parameter file or bag ``metadata.yaml``.
MAX_SMALL_FILE_BYTES = 4 * MiB
#: Deepest nesting of lists and mappings (a scenario needs 5 levels, an abstraction file 9).
MAX_DEPTH = 32
#: Most YAML nodes after alias expansion.
MAX_YAML_NODES = 200_000

ErrorType = Callable[[str], NcsLtlError]

_TAG = "tag:yaml.org,2002:"
_ALLOWED_TAGS = {_TAG + t for t in ("str", "int", "float", "bool", "null", "map", "seq")}


class _Refused(Exception):
    """A document this module refuses (the message is one line; ``line`` is 1-based or None)."""

    def __init__(self, problem: str, line: int | None = None):
        super().__init__(problem)
        self.problem = problem
        self.line = line


# ---------------------------------------------------------------- files
def read_text(path: str | Path, *, limit: int, error: ErrorType, what: str = "file") -> str:
    """The text of a regular file of at most ``limit`` bytes, decoded as strict UTF-8.

    Raises ``error("<path>: <problem>")`` when the file is missing, not a
    regular file, too large, unreadable, not UTF-8 or holds a NUL character.
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise error(f"{p}: no such {what}") from None
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{p}: is a directory, not {_a(what)}")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{p}: is not a regular file (a device or a pipe), not {_a(what)}")
    if st.st_size > limit:
        raise error(f"{p}: {_size(st.st_size)}, more than the {_size(limit)} {_a(what)} may have")
    try:
        with open(p, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise error(f"{p}: cannot read the {what} ({exc.strerror})") from None
    if len(data) > limit:  # it grew while we looked
        raise error(f"{p}: more than the {_size(limit)} {_a(what)} may have")
    return decode_text(data, where=str(p), error=error)


def decode_text(data: bytes, *, where: str, error: ErrorType) -> str:
    """Strict UTF-8 (a leading BOM dropped); refuses NUL characters (binary or UTF-16 data)."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{where}: not UTF-8 text (byte {exc.start} is 0x{data[exc.start]:02x}; "
                    "save the file as UTF-8)") from None
    if "\x00" in text:
        raise error(f"{where}: holds NUL characters (a binary or UTF-16 file, not UTF-8 text)")
    return text


def _a(what: str) -> str:
    return ("an " if what[:1] in "aeiou" else "a ") + what


def _size(n: int) -> str:
    return f"{n / MiB:.1f} MiB" if n >= MiB else f"{n / KiB:.1f} KiB" if n >= KiB else f"{n} bytes"


def load_yaml(path: str | Path, *, limit: int, error: ErrorType, what: str = "YAML file",
              max_depth: int = MAX_DEPTH) -> Any:
    """:func:`read_text` then :func:`parse_yaml`."""
    return parse_yaml(read_text(path, limit=limit, error=error, what=what), where=str(path), error=error,
                      max_depth=max_depth)


def load_json(path: str | Path, *, limit: int, error: ErrorType, what: str = "JSON file",
              max_depth: int = MAX_DEPTH) -> Any:
    """:func:`read_text` then :func:`parse_json`."""
    return parse_json(read_text(path, limit=limit, error=error, what=what), where=str(path), error=error,
                      max_depth=max_depth)


# ---------------------------------------------------------------- YAML
class _StrictLoader(Reader, Scanner, Parser, Composer, SafeConstructor, BaseResolver):
    """PyYAML's safe loader with the YAML 1.2 core schema and the checks of the module docstring."""

    yaml_constructors = dict(SafeConstructor.yaml_constructors)

    def __init__(self, stream: str, max_depth: int, max_nodes: int) -> None:
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        BaseResolver.__init__(self)
        self.max_depth = max_depth
        self.max_nodes = max_nodes
        self._depth = 0
        self._nodes = 0

    # --- composer: depth and node count while the tree is built (PyYAML composes recursively)
    def compose_node(self, parent: Node | None, index: Any) -> Node:
        self._depth += 1
        self._nodes += 1
        try:
            if self._depth > self.max_depth:
                raise _Refused(f"nested more than {self.max_depth} levels deep", self.peek_event().start_mark.line + 1)
            if self._nodes > self.max_nodes:
                raise _Refused(f"more than {self.max_nodes} values", self.peek_event().start_mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    # --- constructor: tags, keys, numbers
    def construct_object(self, node: Node, deep: bool = False) -> Any:
        if node.tag not in _ALLOWED_TAGS:
            tag = node.tag.replace(_TAG, "!!")
            raise _Refused(f"{tag} values are not accepted (only text, numbers, true/false, null, lists and "
                           "mappings)", node.start_mark.line + 1)
        return super().construct_object(node, deep)

    def construct_mapping(self, node: Node, deep: bool = False) -> dict:
        if not isinstance(node, MappingNode):
            raise _Refused("expected a mapping", node.start_mark.line + 1)
        seen: dict[str, int] = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, ScalarNode) or key_node.tag != _TAG + "str":
                raise _Refused("a key must be text (quote it)", key_node.start_mark.line + 1)
            key = key_node.value
            if key in seen:
                raise _Refused(f"duplicate key {key!r} (first at line {seen[key]})", key_node.start_mark.line + 1)
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=True)

    def construct_core_int(self, node: Node) -> int:
        text = str(self.construct_scalar(node))
        sign = -1 if text.startswith("-") else 1
        body = text.lstrip("+-")
        if len(body) > 19:
            raise _Refused(f"integer {text[:24]}... is too large", node.start_mark.line + 1)
        if body.startswith("0o"):
            return sign * int(body[2:], 8)
        if body.startswith("0x"):
            return sign * int(body[2:], 16)
        return sign * int(body, 10)

    def construct_core_float(self, node: Node) -> float:
        text = str(self.construct_scalar(node))
        low = text.lower()
        if low.endswith(".inf"):
            return -math.inf if low.startswith("-") else math.inf
        if low == ".nan":
            return math.nan
        return float(text)


_StrictLoader.add_constructor(_TAG + "int", _StrictLoader.construct_core_int)
_StrictLoader.add_constructor(_TAG + "float", _StrictLoader.construct_core_float)
# The YAML 1.2 core schema's implicit types (https://yaml.org/spec/1.2.2/#1032-tag-resolution); ints first.
_StrictLoader.add_implicit_resolver(_TAG + "bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
_StrictLoader.add_implicit_resolver(_TAG + "int", re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$"),
                                    list("-+0123456789"))
_StrictLoader.add_implicit_resolver(
    _TAG + "float",
    re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
               r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+0123456789."))
_StrictLoader.add_implicit_resolver(_TAG + "null", re.compile(r"^(?:~|null|Null|NULL|)$"), ["~", "n", "N", ""])


def _expanded_size(root: Node, limit: int) -> None:
    """Refuse a node graph whose expansion (aliases copied out) exceeds ``limit`` nodes, or that is recursive."""
    size: dict[int, int] = {}
    open_: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, closing = stack.pop()
        key = id(node)
        children: list[Node] = []
        if isinstance(node, SequenceNode):
            children = list(node.value)
        elif isinstance(node, MappingNode):
            children = [x for pair in node.value for x in pair]
        if closing:
            open_.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            if size[key] > limit:
                raise _Refused(f"expands (through aliases) to more than {limit} values", node.start_mark.line + 1)
            continue
        if key in size:
            continue
        if key in open_:
            raise _Refused("a recursive alias", node.start_mark.line + 1)
        open_.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in size)


def parse_yaml(text: str, *, where: str, error: ErrorType, max_depth: int = MAX_DEPTH,
               max_nodes: int = MAX_YAML_NODES) -> Any:
    """One YAML document as plain Python data (see the module docstring for what is refused)."""
    loader = None
    try:
        loader = _StrictLoader(text, max_depth, max_nodes)  # its reader refuses non-printable characters at once
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, max_nodes)
        return loader.construct_document(node)
    except _Refused as exc:
        at = f" at line {exc.line}" if exc.line else ""
        raise error(f"{where}: refused{at}: {exc.problem}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = (exc.problem or exc.context or "syntax error").splitlines()[0]
        raise error(f"{where}: not valid YAML{at}: {problem}") from None
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise error(f"{where}: not valid YAML: {first}") from None
    except (ValueError, OverflowError) as exc:  # a number PyYAML's grammar accepts and Python cannot convert
        raise error(f"{where}: refused: {exc}") from None
    finally:
        if loader is not None:
            loader.dispose()


# ---------------------------------------------------------------- JSON
def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    d: dict[str, Any] = {}
    for k, v in pairs:
        if k in d:
            raise _Refused(f"duplicate key {k!r}")
        d[k] = v
    return d


_BIG_EXPONENT = re.compile(r"[eE][-+]?0*[1-9][0-9]{2,}")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise _Refused(f"number {text[:24]} overflows to infinity")
    return v


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > 19:
        raise _Refused(f"integer {text[:24]}... is too large")
    return int(text)


def _no_constant(name: str) -> Any:
    raise _Refused(f"{name} is not a number this package accepts (every number must be finite)")


def parse_json(text: str, *, where: str, error: ErrorType, max_depth: int = MAX_DEPTH) -> Any:
    """One JSON document as plain Python data (see the module docstring for what is refused)."""
    # A float overflows only with an exponent of three digits or more; without one, no per-number hook is needed.
    hooks = {"parse_float": _finite_float} if _BIG_EXPONENT.search(text) else {}
    try:
        data = json.loads(text, object_pairs_hook=_no_duplicates, parse_int=_bounded_int,
                          parse_constant=_no_constant, **hooks)
    except _Refused as exc:
        raise error(f"{where}: refused: {exc.problem}") from None
    except RecursionError:
        raise error(f"{where}: refused: nested more than {max_depth} levels deep") from None
    except json.JSONDecodeError as exc:
        raise error(f"{where}: not JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})") from None
    except ValueError as exc:  # e.g. a number the decoder cannot convert
        raise error(f"{where}: not JSON ({exc})") from None
    depth = _json_text_depth(text)  # on valid JSON only: every string is closed, so the scan is linear
    if depth > max_depth:
        raise error(f"{where}: refused: nested {depth} levels deep, more than {max_depth}")
    return data


_JSON_ESCAPE = re.compile(r"\\.")
_JSON_NOT_STRUCTURE = re.compile(r'[^"\[\]{}]+')


def _json_text_depth(text: str) -> int:
    """Deepest bracket nesting of a valid JSON text (brackets inside strings skipped), vectorised, no recursion."""
    if "\\" in text:
        text = _JSON_ESCAPE.sub("", text)  # an escaped quote does not end a string
    outside = "".join(_JSON_NOT_STRUCTURE.sub("", text).split('"')[::2])  # even pieces lie outside strings
    if not outside:
        return 0
    b = np.frombuffer(outside.encode(), dtype=np.uint8)
    return int(np.cumsum(np.where((b == ord("[")) | (b == ord("{")), 1, -1)).max())


def nesting_depth(data: Any) -> int:
    """Deepest nesting of lists/tuples and dicts in ``data`` (a scalar is 0), without recursion."""
    deepest = 0
    stack = [(data, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, dict):
            items = x.values()
        elif isinstance(x, (list, tuple)):
            items = x
        else:
            continue
        deepest = max(deepest, d)
        stack.extend((v, d + 1) for v in items if isinstance(v, (dict, list, tuple)))
    return deepest


# ---------------------------------------------------------------- numbers
def is_number(v: Any) -> bool:
    """A real number (an int or float, not a bool, not a numeric string)."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def number_array(value: Any, max_abs: float = math.inf) -> np.ndarray:
    """Nested lists of real numbers as a float array; ``ValueError`` with a short reason otherwise.

    Refuses strings, booleans and ``None`` anywhere (``numpy.asarray`` would turn
    ``"1.5"`` and ``true`` into numbers), ragged lists, non-finite values and
    magnitudes above ``max_abs``. A numpy array is accepted as it is (its dtype
    must be numeric).
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ValueError("must be numbers")
        arr = value.astype(float)
    else:
        fast = _plain_numbers(value)
        if fast is not None:
            arr = fast
            stack = []
        else:
            stack = [value]
        while stack:
            x = stack.pop()
            if isinstance(x, (list, tuple)):
                stack.extend(x)
            elif isinstance(x, np.ndarray):
                stack.append(x.tolist())
            elif not is_number(x):
                what = "text" if isinstance(x, str) else "true/false" if isinstance(x, (bool, np.bool_)) \
                    else "null" if x is None else type(x).__name__
                raise ValueError(f"must be numbers, found {what} ({_short(x)})")
        if fast is None:
            try:
                arr = np.asarray(value, dtype=float)
            except (ValueError, OverflowError):
                raise ValueError("must be a rectangular list of numbers (a ragged list, or a number too large)") \
                    from None
    if not np.all(np.isfinite(arr)):
        raise ValueError("contains NaN or infinite values")
    if arr.size and float(np.max(np.abs(arr))) > max_abs:
        raise ValueError(f"holds a number of magnitude {float(np.max(np.abs(arr))):.3g}, above the {max_abs:g} allowed")
    return arr


def _plain_numbers(value: Any) -> np.ndarray | None:
    """The float array of a rectangular nest of Python ints and floats, or None (then the slow walk says why)."""
    try:
        obj = np.asarray(value, dtype=object)
    except (ValueError, TypeError):
        return None
    if not set(map(type, obj.flat)) <= {int, float}:
        return None
    try:
        return obj.astype(float)
    except OverflowError:
        return None


def _short(x: Any) -> str:
    r = repr(x)
    return r if len(r) <= 24 else r[:21] + "..."
