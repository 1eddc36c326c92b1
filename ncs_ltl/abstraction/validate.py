# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The one gate every reader of an abstraction file goes through.

:func:`check_abstraction` is called by :func:`ncs_ltl.abstraction.system.from_json_dict`
(and so by ``load_abstraction``, every CLI command, the controller and plant
nodes and the report on a bag's stored abstraction). It refuses, with one
:class:`~ncs_ltl.errors.AbstractionError` line, a document that

1. does not follow :data:`SCHEMA`: a missing or wrong ``format``, a missing or
   unknown field, a string where a boolean or an integer belongs
   (``"exists": "false"``, ``"seed": "abc"``), an array of the wrong shape, or a
   number that is not finite;
2. is inconsistent: the shapes of a transition's arrays against its ``L``, the
   tube vertex count against ``Z_vertices``, the state names against the
   labels, the initial state, the transitions (every ordered pair of states
   exactly once) and the self-loops (every state exactly once), an existing
   transition without samples or a missing one without a reason;
3. holds a stored scenario that does not validate as a scenario (with its
   resource limits), or whose dimensions differ from the model's;
4. fails its certificate (:mod:`ncs_ltl.abstraction.certificate`, the
   independent numpy-only re-check of every tube, the model and the digest).

The certificate is run at every load rather than trusting a stored hash:
on the paper's example it costs about 12 ms of a 170 ms load, the stored
scenario's validation being the larger part (``benchmarks/bench_gate.py``,
measured on a shared machine), and a hash that ``certify`` wrote next to a
file proves nothing against someone who can rewrite the file (W forged and
the digest recomputed), since there is no secret.

:func:`check_document` is steps 1 to 3 alone, for ``ncs-ltl certify``, which
reports the certificate's checks itself.

The schema is a table: a field added to the file format is one line here
(``"new_field": array("L", "n", optional=True)``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import limits
from ..errors import AbstractionError, ScenarioError
from ..safeio import is_number, number_array

FORMAT = "ncs_ltl.abstraction/2"


# ---------------------------------------------------------------- the schema
@dataclass(frozen=True)
class Spec:
    """One field: its kind and, for arrays, its shape in named dimensions.

    ``kind`` is ``text``, ``integer``, ``boolean``, ``number``, ``array``,
    ``mapping`` (any JSON mapping, every number finite), ``objects`` (a list of
    mappings following ``fields``), ``names`` (a list of distinct texts) or
    ``name_map`` (text -> text). A dimension is a name (``"n"``), a name plus an
    offset (``"L+1"``) or an integer; a name is bound by its first use in the
    enclosing object or the document. An integer field with ``dim`` binds that
    dimension to its value.
    """

    kind: str
    shape: tuple[str | int, ...] = ()
    optional: bool = False
    nullable: bool = False
    low: int | None = None
    high: int | None = None
    dim: str | None = None
    const: str | None = None
    pattern: str | None = None
    fields: "dict[str, Spec] | None" = None


def text(**kw: Any) -> Spec:
    return Spec("text", **kw)


def integer(low: int | None = None, high: int | None = None, **kw: Any) -> Spec:
    return Spec("integer", low=low, high=high, **kw)


def boolean(**kw: Any) -> Spec:
    return Spec("boolean", **kw)


def number(**kw: Any) -> Spec:
    return Spec("number", **kw)


def array(*shape: str | int, **kw: Any) -> Spec:
    return Spec("array", shape=shape, **kw)


def mapping(**kw: Any) -> Spec:
    return Spec("mapping", **kw)


def objects(fields: dict[str, Spec], **kw: Any) -> Spec:
    return Spec("objects", fields=fields, **kw)


def obj(fields: dict[str, Spec], **kw: Any) -> Spec:
    return Spec("object", fields=fields, **kw)


SAMPLE: dict[str, Spec] = {
    "centers": array("L+1", "n"),
    "eps": array("L+1"),
    "vertex_inputs": array("L", "p", "m"),
    "nominal_inputs": array("L", "m"),
    "route": array("r", "n"),
    "margins": array("L"),
}

TRANSITION: dict[str, Spec] = {
    "source": text(),
    "target": text(),
    "exists": boolean(),
    "reason": text(nullable=True),
    "L": integer(0, limits.MAX_TRANSITION_STEPS, dim="L"),
    "checks": mapping(),
    "samples": objects(SAMPLE),
    "time_s": number(optional=True),
    "transmissions_lower_bound": integer(0, nullable=True),  # abstraction/costs.py (null when missing)
    "nominal_speed": number(optional=True, nullable=True),  # the pace chosen (build.py; null when missing)
}

SELF_LOOP: dict[str, Spec] = {
    "region": text(),
    "exists": boolean(),
    "reason": text(nullable=True),
    "vertices": array("q", "n"),
    "vertex_inputs": array("q", "m"),
    "transmissions_lower_bound": number(nullable=True),  # sends per step of a stay (null when missing)
    "center": array("n", nullable=True),  # an inner stay set center + eps Z (both null: the region itself)
    "eps": number(nullable=True),
}

#: The abstraction file, field by field (in the order dimensions are bound: the model first).
SCHEMA: dict[str, Spec] = {
    "format": text(const=FORMAT),
    "package_version": text(optional=True),
    "scenario_digest": text(pattern=r"[0-9a-f]{64}"),
    "scenario": mapping(),
    "model": obj({"A": array("n", "n"), "B": array("n", "m")}),
    "Z_vertices": array("p", "n"),
    "Z": obj({"H": array("zq", "n"), "b": array("zq")}, nullable=True),  # the tube shape used (null: hand-built)
    "states": Spec("names"),
    "labels": Spec("name_map"),
    "init": text(),
    "transitions": objects(TRANSITION),
    "self_loops": objects(SELF_LOOP),
    "seed": integer(0, limits.MAX_SEED, optional=True),
    "build_time_s": number(optional=True),
}


class _Invalid(Exception):
    """A schema or consistency failure at ``where`` (joined into one line by :func:`check_document`)."""

    def __init__(self, where: str, problem: str):
        super().__init__(f"{where}: {problem}")


# ---------------------------------------------------------------- checking
def _dims_of(shape: tuple[str | int, ...], dims: dict[str, int], actual: tuple[int, ...], where: str) -> None:
    if 0 in actual:
        raise _Invalid(where, "is empty")
    if len(actual) != len(shape):
        raise _Invalid(where, f"expected {len(shape)} dimensions ({', '.join(map(str, shape))}), got shape {actual}")
    for want, got in zip(shape, actual):
        if isinstance(want, int):
            expect = want
        else:
            name, _, off = want.partition("+")
            if name not in dims:
                dims[name] = got - int(off or 0)
                continue
            expect = dims[name] + int(off or 0)
        if got != expect:
            raise _Invalid(where, f"shape {actual} does not fit ({', '.join(map(str, shape))}) with "
                                  + ", ".join(f"{k} = {v}" for k, v in dims.items()))


def _finite_everywhere(value: Any, where: str) -> None:
    stack = [value]
    while stack:
        x = stack.pop()
        if isinstance(x, dict):
            if not all(isinstance(k, str) for k in x):
                raise _Invalid(where, "has a key that is not text")
            stack.extend(x.values())
        elif isinstance(x, (list, tuple)):
            stack.extend(x)
        elif isinstance(x, float) and not math.isfinite(x):
            raise _Invalid(where, "holds a NaN or infinite number")
        elif not (x is None or isinstance(x, (str, bool, int, float))):
            raise _Invalid(where, f"holds a {type(x).__name__}, not plain JSON data")


def _check_value(spec: Spec, value: Any, where: str, dims: dict[str, int], out: dict[str, Any]) -> Any:
    if value is None and spec.nullable:
        return None
    kind = spec.kind
    if kind == "text":
        if not isinstance(value, str):
            raise _Invalid(where, f"must be text, got {_describe(value)}")
        if spec.const is not None and value != spec.const:
            raise _Invalid(where, f"is {value[:40]!r}, not {spec.const!r} (not an abstraction file of this version)")
        if spec.pattern is not None and not re.fullmatch(spec.pattern, value):
            raise _Invalid(where, f"{value[:40]!r} is not of the form {spec.pattern}")
        return value
    if kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Invalid(where, f"must be an integer, got {_describe(value)}")
        if (spec.low is not None and value < spec.low) or (spec.high is not None and value > spec.high):
            raise _Invalid(where, f"must be in [{spec.low}, {spec.high}], got {value}")
        if spec.dim:
            dims[spec.dim] = value
        return value
    if kind == "boolean":
        if not isinstance(value, bool):
            raise _Invalid(where, f"must be true or false, got {_describe(value)}")
        return value
    if kind == "number":
        if not is_number(value) or not math.isfinite(value):
            raise _Invalid(where, f"must be a finite number, got {_describe(value)}")
        return value
    if kind == "array":
        try:
            arr = number_array(value)
        except ValueError as exc:
            raise _Invalid(where, str(exc)) from None
        _dims_of(spec.shape, dims, arr.shape, where)
        return arr
    if kind == "mapping":
        if not isinstance(value, dict):
            raise _Invalid(where, f"must be a mapping, got {_describe(value)}")
        _finite_everywhere(value, where)
        return value
    if kind == "names":
        if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
            raise _Invalid(where, "must be a non-empty list of names")
        if len(set(value)) != len(value):
            raise _Invalid(where, "lists a name twice")
        return value
    if kind == "name_map":
        if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
            raise _Invalid(where, "must map names to text")
        return value
    if kind == "object":
        return _check_object(spec.fields or {}, value, where, dims)
    if kind == "objects":
        if not isinstance(value, list):
            raise _Invalid(where, f"must be a list, got {_describe(value)}")
        return [_check_object(spec.fields or {}, v, f"{where}[{i}]", dict(dims)) for i, v in enumerate(value)]
    raise AssertionError(f"unknown kind {kind!r}")  # pragma: no cover - the table above uses only these


def _check_object(fields: dict[str, Spec], value: Any, where: str, dims: dict[str, int]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _Invalid(where, f"must be a mapping, got {_describe(value)}")
    unknown = [k for k in value if k not in fields]
    if unknown:
        raise _Invalid(f"{where}.{unknown[0]}" if where else str(unknown[0]),
                       f"unknown field (expected {', '.join(fields)})")
    out: dict[str, Any] = {}
    for name, spec in fields.items():
        here = f"{where}.{name}" if where else name
        if name not in value:
            if spec.optional:
                continue
            raise _Invalid(here, "missing")
        out[name] = _check_value(spec, value[name], here, dims, out)
    return out


def _describe(value: Any) -> str:
    if isinstance(value, str):
        return f"the text {value[:24]!r}"
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, (list, dict)):
        return "a list" if isinstance(value, list) else "a mapping"
    return repr(value)


def _consistency(doc: dict[str, Any]) -> None:
    states = doc["states"]
    names = set(states)
    n, m = doc["model"]["A"].shape[0], doc["model"]["B"].shape[1]
    if n > limits.MAX_STATE_DIM or m > limits.MAX_INPUT_DIM or n < 1 or m < 1:
        raise _Invalid("model", f"{n} states and {m} inputs (1 to {limits.MAX_STATE_DIM} and "
                                f"1 to {limits.MAX_INPUT_DIM} are supported)")
    if doc["Z_vertices"].shape[0] < n + 1:
        raise _Invalid("Z_vertices", f"{doc['Z_vertices'].shape[0]} vertices cannot span a polytope in {n} dimensions")
    if len(states) > limits.MAX_REGIONS:
        raise _Invalid("states", f"{len(states)} states, more than the {limits.MAX_REGIONS} allowed")
    if set(doc["labels"]) != names:
        raise _Invalid("labels", "must give a proposition for every state and nothing else")
    if doc["init"] not in names:
        raise _Invalid("init", f"{doc['init'][:40]!r} is not a state")
    seen: set[tuple[str, str]] = set()
    for i, t in enumerate(doc["transitions"]):
        where = f"transitions[{i}]"
        pair = (t["source"], t["target"])
        if pair[0] not in names or pair[1] not in names or pair[0] == pair[1]:
            raise _Invalid(where, f"{pair[0][:40]!r} -> {pair[1][:40]!r} is not a pair of two different states")
        if pair in seen:
            raise _Invalid(where, f"{pair[0]} -> {pair[1]} is listed twice")
        seen.add(pair)
        if t["exists"]:
            if t["L"] < 1 or not t["samples"] or t["reason"] is not None:
                raise _Invalid(where, "an existing transition needs L >= 1, at least one tube sample and no reason")
        elif t["samples"] or t["L"] != 0 or not t["reason"]:
            raise _Invalid(where, "a missing transition has L = 0, no samples and a reason")
    if len(seen) != len(names) * (len(names) - 1):
        raise _Invalid("transitions", f"list {len(seen)} pairs; every ordered pair of the {len(names)} states "
                                      "must appear once")
    regions = [s["region"] for s in doc["self_loops"]]
    if sorted(regions) != sorted(states):
        raise _Invalid("self_loops", "must list every state exactly once")
    for i, s in enumerate(doc["self_loops"]):
        if s["exists"] and (s["reason"] is not None or s["vertices"].shape[0] < n + 1):
            raise _Invalid(f"self_loops[{i}]", "an existing self-loop needs the region's vertices and no reason")
        if not s["exists"] and not s["reason"]:
            raise _Invalid(f"self_loops[{i}]", "a missing self-loop needs a reason")
        if (s["center"] is None) != (s["eps"] is None) or (s["eps"] is not None and not s["eps"] > 0):
            raise _Invalid(f"self_loops[{i}]", "center and eps go together (an inner stay set), with eps > 0")


def check_document(doc: Any) -> None:
    """Steps 1 to 3 of the module docstring: schema, consistency, the stored scenario (one-line AbstractionError)."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else None
        old = isinstance(got, str) and got.startswith("ncs_ltl.abstraction/")
        raise AbstractionError(f"not an abstraction file (format is {'missing' if got is None else repr(got)[:48]}, "
                               f"not {FORMAT!r})" + ("; an older format: rebuild it with 'ncs-ltl abstract'" if old
                                                     else ""))
    try:
        checked = _check_object(SCHEMA, doc, "", {})
        _consistency(checked)
    except _Invalid as exc:
        raise AbstractionError(f"malformed abstraction file: {exc}") from None
    from ..config import scenario_from_dict

    try:
        scenario = scenario_from_dict(doc["scenario"])
    except ScenarioError as exc:
        raise AbstractionError(f"malformed abstraction file: scenario: {exc}") from None
    n, m = checked["model"]["B"].shape
    if (scenario.n, scenario.m) != (n, m):
        raise AbstractionError(f"malformed abstraction file: model: {n} states and {m} inputs, the stored scenario "
                               f"has {scenario.n} and {scenario.m}")


def check_abstraction(doc: Any) -> None:
    """The whole gate (module docstring): :func:`check_document`, then the certificate."""
    from .certificate import certify_dict

    check_document(doc)
    with np.errstate(all="ignore"):  # a forged number that overflows is reported by its failed check, not printed
        report = certify_dict(doc)
    bad = report.failures
    if bad:
        more = f" (and {len(bad) - 1} more; 'ncs-ltl certify FILE' lists them)" if len(bad) > 1 else ""
        raise AbstractionError(f"fails its certificate: {bad[0].name}: {bad[0].detail}{more}")
