# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""A seeded corpus of hostile inputs: damaged scenario files, abstraction files and bags.

Nothing but this generator is committed: each :class:`Case` writes its input
into a folder when asked. The corpus holds the cases the hostile test of issue
13 found (``A[0][0] = 1e308``, ``period: 1e-300``, YAML bombs, a duplicated
``x0``, eps x10, A/B swapped, W forged with the digest recomputed, a directory
named like the ``.mcap``...), more of the same kind, and seeded random
mutations of leaves of the valid inputs (a number replaced by a numeric
string, a boolean, null, NaN, a list, a huge integer...; a tube number pushed
where it cannot be certified; a bag cut at random places).

Each case says what a correct outcome is (:data:`REFUSED`, :data:`UNCERTIFIED`,
:data:`SAME`, :data:`DAMAGED`, :data:`FAILED`); ``test_hostile.py`` runs every
case through every command that reads such a file and checks it.
"""

from __future__ import annotations

import copy
import json
import os
import random
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

#: Every reader refuses it: exit status 2 and exactly one line ``ncs-ltl: error: ...`` (or one-line NcsLtlError).
REFUSED = "refused"
#: Well-formed but its tubes (or model, or digest) do not hold: ``certify`` exits 1 naming the failed check,
#: every other reader refuses it in one line ("fails its certificate").
UNCERTIFIED = "uncertified"
#: Harmless: every command succeeds with results identical to those of the unchanged input.
SAME = "same"
#: A damaged bag: the report refuses it in one line (exit 2) or gives the verdict FAILED (exit 1), never OK.
DAMAGED = "damaged"
#: The report gives the verdict FAILED (exit 1) and names the cause (``needle``).
FAILED = "failed"

SEED = 13


@dataclass(frozen=True)
class Case:
    """One hostile input: ``make(folder)`` writes it and returns the path to hand to the commands."""

    kind: str  # "scenario", "abstraction" or "bag"
    name: str
    make: Callable[[Path], Path] = field(repr=False)
    expect: str
    needle: str = ""  # a fragment the error line (or the verdict) must contain
    build: bool = False  # scenarios: also run 'ncs-ltl abstract' on it (the slow path; a few cases only)


# ---------------------------------------------------------------- helpers


def _T(topic: str) -> str:
    """The name a topic of :mod:`ncs_ltl.ros.messages` is recorded under by nodes in the root namespace."""
    return topic if topic.startswith("/") else "/" + topic


def _write_text(name: str, text: str, encoding: str = "utf-8") -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        p = folder / name
        p.write_bytes(text.encode(encoding))
        return p
    return make


def _write_bytes(name: str, data: bytes) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        p = folder / name
        p.write_bytes(data)
        return p
    return make


def _special(name: str, kind: str, sparse_size: int = 0) -> Callable[[Path], Path]:
    """A path that is a directory, missing, a FIFO, a symlink loop or a sparse file of ``sparse_size`` bytes."""
    def make(folder: Path) -> Path:
        p = folder / name
        if kind == "dir":
            p.mkdir()
        elif kind == "fifo":
            os.mkfifo(p)
        elif kind == "loop":
            p.symlink_to(p)
        elif kind == "sparse":
            with open(p, "wb") as fh:
                fh.truncate(sparse_size)
        return p
    return make


def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    """Paths of the numeric leaves of a nest of dicts and lists."""
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _leaves(v, path + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _leaves(v, path + (i,))
    elif isinstance(d, (int, float)) and not isinstance(d, bool):
        out.append(path)
    return out


def _get(d: Any, path: tuple) -> Any:
    for k in path:
        d = d[k]
    return d


def _set(d: Any, path: tuple, value: Any) -> None:
    _get(d, path[:-1])[path[-1]] = value


def _nested(depth: int) -> Any:
    x: Any = 0
    for _ in range(depth):
        x = [x]
    return x


def _top_blocks(text: str) -> list[str]:
    """The top-level entries of a block mapping, each with its indented lines and the comments above it."""
    blocks: list[str] = []
    pending = ""
    for line in text.splitlines(keepends=True):
        if line.startswith((" ", "\t")) and blocks:
            blocks[-1] += pending + line
            pending = ""
        elif line.startswith("#") or not line.strip():
            pending += line
        else:
            blocks.append(pending + line)
            pending = ""
    if pending:
        blocks[-1] += pending
    return blocks


def _bomb_yaml(levels: int = 9, fan: int = 10) -> str:
    lines = ["a0: &a0 [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * fan) + "]")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- scenarios
def scenario_cases(base_text: str, seed: int = SEED) -> list[Case]:
    """Scenario files derived from the example's text (``config/paper_example.yaml``)."""
    base = yaml.safe_load(base_text)
    cases: list[Case] = []

    def data(name: str, mutate: Callable[[dict], Any], expect: str = REFUSED, needle: str = "",
             build: bool = False) -> None:
        d = copy.deepcopy(base)
        mutate(d)
        text = yaml.safe_dump(d, sort_keys=False, default_flow_style=None, allow_unicode=True)
        cases.append(Case("scenario", name, _write_text(f"{name}.yaml", text), expect, needle, build))

    def text(name: str, body: str, expect: str = REFUSED, needle: str = "", encoding: str = "utf-8",
             build: bool = False) -> None:
        cases.append(Case("scenario", name, _write_text(f"{name}.yaml", body, encoding), expect, needle, build))

    def sub(old: str, new: str) -> str:
        assert old in base_text, old
        return base_text.replace(old, new, 1)

    A = ("dynamics", "continuous", "A")
    # --- what the issue found
    data("A00_1e308", lambda d: _set(d, A + (0, 0), 1e308), needle="magnitude")
    data("B_zero", lambda d: _set(d, ("dynamics", "continuous", "B"), [[0.0, 0.0], [0.0, 0.0]]), needle="B")
    data("period_1e-300", lambda d: _set(d, ("dynamics", "period"), 1e-300), needle="steps")
    data("horizon_1e9_int", lambda d: _set(d, ("horizon",), 10**9), needle="horizon")
    text("horizon_1e9_float", sub("horizon: 10", "horizon: 1e9"), needle="horizon")
    text("date", sub("x0: [-4.0, -4.0]", "x0: 2024-01-01"), needle="x0")
    text("timestamp", sub("period: 0.05", "period: 2001-12-14t21:59:43.10-05:00"), needle="period")
    text("tag_binary", sub("name: paper_example", "name: !!binary aGVsbG8="), needle="!!binary")
    text("tag_set", sub("x0: [-4.0, -4.0]", "x0: !!set {-4.0, -3.0}"), needle="!!set")
    text("tag_timestamp", sub("period: 0.05", "period: !!timestamp 2001-12-14"), needle="!!timestamp")
    text("tag_python", sub("name: paper_example", "name: !!python/object/apply:os.system ['true']"),
         needle="!!python")
    text("tag_custom", sub("horizon: 10", "horizon: !horizon 10"), needle="!horizon")
    text("latin1", sub("description: >-", "description: >-\n  caf\u00e9 (Latin-1)"), needle="UTF-8",
         encoding="latin-1")
    text("utf16_bom", base_text, needle="UTF-8", encoding="utf-16")
    text("utf16le_no_bom", base_text, needle="NUL", encoding="utf-16-le")
    cases.append(Case("scenario", "binary", _write_bytes("binary.yaml", random.Random(seed).randbytes(4096)),
                      REFUSED))
    text("nesting_900", base_text + "extra: " + json.dumps(_nested(900)) + "\n", needle="deep")
    text("yaml_bomb", base_text + _bomb_yaml(), needle="expands")
    text("recursive_alias", base_text + "loop: &x [1, *x]\n", needle="recursive")
    text("size_50MB", base_text + "# " + "x" * (50 << 20) + "\n", needle="MiB")
    text("duplicate_x0", base_text + "x0: [-3.9, -4.0]\n", needle="duplicate key 'x0'")
    text("duplicate_nested", sub("U: {linf: 6.0}", "U: {linf: 6.0, linf: 5.0}"), needle="duplicate key")
    data("quoted_x0", lambda d: _set(d, ("x0",), ["-4.0", "-4.0"]), needle="text")
    data("quoted_linf", lambda d: _set(d, ("sets", "U"), {"linf": "6"}), needle="linf")
    data("quoted_period", lambda d: _set(d, ("dynamics", "period"), "0.05"), needle="period")
    data("quoted_horizon", lambda d: _set(d, ("horizon",), "10"), needle="horizon")
    data("nominal_speed_1e300", lambda d: d["abstraction"].update(nominal_speed=1e300), needle="nominal_speed")
    data("nominal_speed_unreachable", lambda d: d["abstraction"].update(nominal_speed=1e5), needle="nominal_speed")
    data("nominal_speed_crawl", lambda d: d["abstraction"].update(nominal_speed=1e-9), needle="steps")
    # --- more of the same kind
    data("A_nan", lambda d: _set(d, A + (0, 1), float("nan")), needle="NaN")
    data("A_inf", lambda d: _set(d, A + (1, 0), float("-inf")), needle="NaN")
    data("A_huge_expm", lambda d: _set(d, A + (0, 0), 1e9), needle="not finite")
    data("A_unstable_step", lambda d: _set(d, A + (0, 0), 1e4), needle="ill-conditioned")
    data("period_zero", lambda d: _set(d, ("dynamics", "period"), 0), needle="period")
    data("period_negative", lambda d: _set(d, ("dynamics", "period"), -0.05), needle="period")
    data("period_huge", lambda d: _set(d, ("dynamics", "period"), 1e300), needle="period")
    data("period_bool", lambda d: _set(d, ("dynamics", "period"), True), needle="period")
    data("horizon_zero", lambda d: _set(d, ("horizon",), 0), needle="horizon")
    data("horizon_float", lambda d: _set(d, ("horizon",), 10.5), needle="horizon")
    data("dim_9", lambda d: d["dynamics"]["continuous"].update(A=[[0.0] * 9] * 9, B=[[1.0] * 2] * 9), needle="9 states")
    data("H_10000_rows", lambda d: _set(d, ("regions", "R1"), {"H": [[1.0, 0.0]] * 10000, "b": [1.0] * 10000}),
         needle="rows")
    many = {f"S{i}": {"box": [[-5 + 0.2 * i, -4.9 + 0.2 * i], [4.7, 4.8]]} for i in range(40)}
    data("regions_40", lambda d: d["regions"].update(many), needle="regions")
    data("seed_2_40", lambda d: d["abstraction"].update(seed=2**40), needle="seed")
    data("seed_text", lambda d: d["abstraction"].update(seed="abc"), needle="seed")
    data("planner_iterations_1e12", lambda d: d["abstraction"].update(planner_iterations=10**12),
         needle="planner_iterations")
    data("planner_unknown", lambda d: d["abstraction"].update(planner="prm"), needle="planner")
    text("yes_for_bool", base_text + "  second_stage: yes\n", needle="second_stage")
    text("sexagesimal", sub("period: 0.05", "period: 1:30"), needle="period")
    text("big_int", sub("x0: [-4.0, -4.0]", "x0: [-4.0, 99999999999999999999999999]"), needle="too large")
    text("merge_key", base_text + "defaults: &d {horizon: 10}\n<<: *d\n", needle="unknown key")
    text("unknown_key", base_text + "horizn: 10\n", needle="horizn")
    text("empty_file", "", needle="mapping")
    text("null_document", "null\n", needle="mapping")
    text("list_document", "- 1\n- 2\n", needle="mapping")
    text("scalar_document", "just text\n", needle="mapping")
    text("two_documents", base_text + "---\nname: other\n", needle="YAML")
    text("not_yaml", "name: [unclosed\nx0: {\n", needle="YAML")
    text("control_char", sub("name: paper_example", "name: paper\x07example"), needle="YAML")
    data("x0_outside", lambda d: _set(d, ("x0",), [0.0, 4.5]), needle="x0")
    data("regions_overlap", lambda d: _set(d, ("regions", "R2", "box"), [[-3.1, -2.1], [2.1, 3.1]]), needle="overlap")
    data("region_in_obstacle", lambda d: _set(d, ("regions", "R3", "box"), [[-0.5, 0.5], [-0.5, 0.5]]),
         needle="obstacle")
    data("mapping_as_list", lambda d: _set(d, ("sets",), [1, 2, 3]), needle="sets")
    data("polytope_unbounded", lambda d: _set(d, ("sets", "W"), {"H": [[1.0, 0.0]], "b": [1.0]}), needle="sets.W")
    cases.append(Case("scenario", "directory", _special("directory.yaml", "dir"), REFUSED, "directory"))
    cases.append(Case("scenario", "missing", _special("missing.yaml", "missing"), REFUSED, "no such"))
    cases.append(Case("scenario", "fifo", _special("fifo.yaml", "fifo"), REFUSED, "regular file"))
    cases.append(Case("scenario", "symlink_loop", _special("loop.yaml", "loop"), REFUSED, "cannot read"))
    cases.append(Case("scenario", "sparse_2GB", _special("sparse.yaml", "sparse", 2 << 30), REFUSED, "MiB"))
    # --- required keys deleted
    for path in [("dynamics", "period"), A, ("sets", "W"), ("workspace", "outer"), ("x0",), ("regions", "R1", "box")]:
        data("missing_" + "_".join(map(str, path)), lambda d, p=path: _get(d, p[:-1]).pop(p[-1]),
             needle=str(path[-1]) if path[-1] != "box" else "R1")
    # --- harmless: the same scenario written otherwise (same digest, same results)
    text("key_reorder", "".join(reversed(_top_blocks(base_text))), SAME, build=True)
    text("crlf_bom", "\ufeff" + base_text.replace("\n", "\r\n"), SAME)
    data("redumped_block_style", lambda d: None, SAME)
    text("comments_everywhere", "".join(f"# comment {i}\n{b}" for i, b in enumerate(_top_blocks(base_text))), SAME)
    text("document_markers", "%YAML 1.1\n---\n" + base_text + "...\n", SAME)
    text("octal_looking_horizon", sub("horizon: 10", "horizon: 010"), SAME)  # YAML 1.2: decimal 10
    text("alias_rows", sub("outer: {box: [[-5, 5], [-5, 5]]}", "outer: {box: [&row [-5, 5], *row]}"), SAME)
    text("quoted_keys_and_names", sub("name: paper_example", '"name": "paper_example"'), SAME)
    text("explicit_core_tags", sub("horizon: 10", "horizon: !!int 10"), SAME)
    # --- seeded random leaf mutations: a number replaced by something that is not a usable number
    rng = random.Random(seed)
    leaves = _leaves(base)
    hostile: list[tuple[str, Any]] = [
        ("numeric_text", "6"), ("true", True), ("null", None), ("nan", float("nan")), ("inf", float("inf")),
        ("1e308", 1e308), ("list", [1.0, 2.0]), ("mapping", {"value": 1.0}), ("huge_int", 10**30),
        ("date_text", "2024-01-01"), ("hex_text", "0x1g"), ("empty_text", ""),
    ]
    for i in range(12):
        path = rng.choice(leaves)
        label, value = hostile[i % len(hostile)]
        data(f"leaf{i:02d}_{'.'.join(map(str, path))}={label}", lambda d, p=path, v=value: _set(d, p, v))
    return cases


# ---------------------------------------------------------------- abstraction files
def abstraction_cases(base_doc: dict, seed: int = SEED) -> list[Case]:
    """Abstraction files derived from the example's (a parsed, certified document)."""
    from ncs_ltl.config import scenario_digest

    cases: list[Case] = []

    def doc(name: str, mutate: Callable[[dict], Any], expect: str = REFUSED, needle: str = "",
            dump: Callable[[dict], str] = lambda d: json.dumps(d, separators=(",", ":"))) -> None:
        d = copy.deepcopy(base_doc)
        mutate(d)
        body = dump(d).replace('"__INF__"', "1e999").replace('"__NAN__"', "NaN")
        cases.append(Case("abstraction", name, _write_text(f"{name}.json", body), expect, needle))

    def raw(name: str, data: bytes, needle: str = "") -> None:
        cases.append(Case("abstraction", name, _write_bytes(f"{name}.json", data), REFUSED, needle))

    base_text = json.dumps(base_doc, separators=(",", ":"))
    t0 = lambda d: d["transitions"][0]  # noqa: E731
    s0 = lambda d: d["transitions"][0]["samples"][0]  # noqa: E731

    def forge_W(d: dict) -> None:
        d["scenario"]["sets"]["W"] = {"linf": 0.5}
        d["scenario_digest"] = scenario_digest(d["scenario"])

    def swap(a: str, b: str) -> Callable[[dict], None]:
        def f(d: dict) -> None:
            s = s0(d)
            s[a], s[b] = s[b], s[a]
        return f

    # --- what the issue found
    doc("no_format", lambda d: d.pop("format"), needle="format")
    doc("format_next", lambda d: d.update(format="ncs_ltl.abstraction/3"), needle="format")  # a future version
    doc("format_1", lambda d: d.update(format="ncs_ltl.abstraction/1"), needle="older format")  # rebuild it
    doc("seed_text", lambda d: d.update(seed="abc"), needle="seed")
    doc("exists_text", lambda d: t0(d).update(exists="false"), needle="exists")
    doc("eps_x10", lambda d: s0(d).update(eps=[10 * e for e in s0(d)["eps"]]), UNCERTIFIED, "vertex_map")
    doc("eps_nan", lambda d: s0(d)["eps"].__setitem__(5, "__NAN__"), needle="NaN")
    doc("inputs_inf", lambda d: s0(d)["vertex_inputs"][0][0].__setitem__(0, "__INF__"), needle="infinity")
    doc("A_B_swapped", lambda d: d["model"].update(A=d["model"]["B"], B=d["model"]["A"]), UNCERTIFIED, "model")
    doc("W_forged_digest_recomputed", forge_W, UNCERTIFIED, "vertex_map")
    doc("nesting_900", lambda d: t0(d)["checks"].update(deep=_nested(900)), needle="deep")
    doc("swapped_centers_eps", swap("centers", "eps"), needle="centers")
    doc("swapped_inputs_route", swap("vertex_inputs", "route"), needle="vertex_inputs")
    # --- types and structure
    doc("format_int", lambda d: d.update(format=1), needle="format")
    doc("exists_int", lambda d: t0(d).update(exists=1), needle="exists")
    doc("L_text", lambda d: t0(d).update(L=str(t0(d)["L"])), needle=".L")
    doc("L_float", lambda d: t0(d).update(L=float(t0(d)["L"])), needle=".L")
    doc("L_negative", lambda d: t0(d).update(L=-1), needle=".L")
    doc("L_1e9", lambda d: t0(d).update(L=10**9), needle=".L")
    doc("L_off_by_one", lambda d: t0(d).update(L=t0(d)["L"] + 1), needle="shape")
    doc("number_as_text", lambda d: s0(d)["centers"][3].__setitem__(1, "1.5"), needle="text")
    doc("number_as_bool", lambda d: s0(d)["eps"].__setitem__(0, True), needle="true/false")
    doc("number_as_null", lambda d: s0(d)["margins"].__setitem__(0, None), needle="null")
    doc("ragged_centers", lambda d: s0(d)["centers"][2].append(0.0), needle="centers")
    doc("empty_samples_of_existing", lambda d: t0(d).update(samples=[]), needle="transitions[0]")
    doc("missing_without_reason", lambda d: t0(d).update(exists=False, samples=[], L=0, reason=None),
        needle="reason")
    doc("missing_pair", lambda d: d["transitions"].pop(), needle="pair")
    doc("duplicated_pair", lambda d: d["transitions"].append(copy.deepcopy(d["transitions"][0])), needle="twice")
    doc("unknown_state", lambda d: t0(d).update(source="R9"), needle="R9")
    doc("init_not_a_state", lambda d: d.update(init="nowhere"), needle="init")
    doc("labels_missing", lambda d: d["labels"].pop("R1"), needle="labels")
    doc("states_duplicated", lambda d: d["states"].append("R1"), needle="states")
    doc("self_loop_missing", lambda d: d["self_loops"].pop(), needle="self_loops")
    doc("unknown_field", lambda d: d.update(trusted=True), needle="unknown field")
    doc("missing_model", lambda d: d.pop("model"), needle="model")
    doc("model_3x3", lambda d: d["model"].update(A=[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]), needle="model")
    doc("checks_not_mapping", lambda d: t0(d).update(checks=[1, 2]), needle="checks")
    doc("stored_scenario_text_x0", lambda d: d["scenario"].update(x0=["-4", "-4"]), needle="scenario")
    doc("stored_scenario_A_1e308", lambda d: d["scenario"]["dynamics"]["continuous"]["A"][0].__setitem__(0, 1e308),
        needle="scenario")
    doc("stored_scenario_not_mapping", lambda d: d.update(scenario=[1]), needle="scenario")
    doc("digest_not_hex", lambda d: d.update(scenario_digest="xyz"), needle="scenario_digest")
    doc("duplicate_key_text", lambda d: None, needle="duplicate key",
        dump=lambda d: json.dumps(d, separators=(",", ":")).replace('{"format":', '{"seed":7,"format":', 1)
        .replace('"seed":0}', '"seed":0,"seed":1}'))
    # --- certificate failures (every number finite and well-shaped, but the claims do not hold)
    doc("digest_stale", lambda d: d["scenario"].update(horizon=11), UNCERTIFIED, "digest")
    doc("Z_vertex_moved", lambda d: d["Z_vertices"][0].__setitem__(0, 0.9), UNCERTIFIED, "structure")
    doc("self_loop_input_off", lambda d: d["self_loops"][0]["vertex_inputs"][0].__setitem__(0, 50.0), UNCERTIFIED,
        "R1->R1")
    doc("margins_inflated", lambda d: s0(d)["margins"].__setitem__(3, 5.0), UNCERTIFIED, "margins")
    # --- files that are not abstraction files
    raw("truncated", base_text[: len(base_text) // 2].encode(), needle="not JSON")
    raw("empty", b"", needle="not JSON")
    raw("garbage", random.Random(seed + 1).randbytes(2048), needle="UTF-8")
    raw("utf16", base_text[:4000].encode("utf-16"), needle="UTF-8")
    name = json.dumps(base_doc["scenario"]["name"])
    raw("latin1_string", base_text.replace(name, '"caf\u00e9"', 1).encode("latin-1"), needle="UTF-8")
    raw("yaml_not_json", b"format: ncs_ltl.abstraction/1\n", needle="not JSON")
    raw("json_list", b"[1, 2, 3]", needle="format")
    raw("nesting_100000", b"[" * 100000 + b"]" * 100000, needle="deep")
    cases.append(Case("abstraction", "directory", _special("directory.json", "dir"), REFUSED, "directory"))
    cases.append(Case("abstraction", "missing", _special("missing.json", "missing"), REFUSED, "no such"))
    cases.append(Case("abstraction", "fifo", _special("fifo.json", "fifo"), REFUSED))
    cases.append(Case("abstraction", "sparse_200MB", _special("sparse.json", "sparse", 200 << 20), REFUSED, "MiB"))
    # --- harmless: the same document written otherwise
    doc("keys_reversed", lambda d: None, SAME, dump=lambda d: json.dumps(_reverse_keys(d)))  # not the regions' order
    doc("pretty_printed", lambda d: None, SAME, dump=lambda d: json.dumps(d, indent=2))
    doc("ascii_escapes", lambda d: None, SAME,
        dump=lambda d: json.dumps(d).replace('"R1"', '"\\u00521"').replace('"p1"', '"\\u0070\\u0031"'))
    # --- seeded random: leaves replaced (schema), tube numbers pushed out of bounds (certificate)
    rng = random.Random(seed)
    arrays = [(i, j, key) for i, t in enumerate(base_doc["transitions"]) for j, _ in enumerate(t["samples"])
              for key in ("centers", "eps", "vertex_inputs", "nominal_inputs", "route", "margins")]
    bad_values = ["1.5", True, None, [], {}, "__INF__", "__NAN__"]
    for i in range(10):
        ti, sj, key = rng.choice(arrays)
        leaf = rng.choice(_leaves(base_doc["transitions"][ti]["samples"][sj][key]))
        value = bad_values[i % len(bad_values)]
        doc(f"leaf{i:02d}_t{ti}_s{sj}_{key}", lambda d, p=("transitions", ti, "samples", sj, key) + leaf, v=value:
            _set(d, p, v))
    pushes = [("vertex_inputs", 100.0, "inputs_in_U"), ("centers", 50.0, "inside_outer"), ("eps", 2.0, "terminal")]
    for i in range(6):
        ti = rng.randrange(len(base_doc["transitions"]))
        key, delta, check = pushes[i % len(pushes)]
        arr = base_doc["transitions"][ti]["samples"][0][key]
        if key == "eps":
            leaf: tuple = (len(arr) - 1,)  # the last tube, which must fit in the target region
        else:
            leaf = rng.choice(_leaves(arr))
        p = ("transitions", ti, "samples", 0, key) + leaf
        doc(f"push{i:02d}_t{ti}_{key}", lambda d, p=p, dv=delta: _set(d, p, _get(d, p) + dv), UNCERTIFIED, check)
    return cases


def _reverse_keys(x: Any, key: str = "") -> Any:
    """Every mapping's keys in reverse order, but for the scenario's regions (their order gives the states')."""
    if isinstance(x, dict):
        return {k: _reverse_keys(x[k], k) for k in (list(x) if key == "regions" else reversed(list(x)))}
    if isinstance(x, list):
        return [_reverse_keys(v) for v in x]
    return x


# ---------------------------------------------------------------- the small base
#: The formula the small base is planned and recorded for.
SMALL_FORMULA = "G(F p1 & F p2)"


def small_scenario_text(example_text: str) -> str:
    """The example cut to two regions of interest and one obstacle: the base of the abstraction and bag cases.

    Its abstraction file is 48 KB (the example's 0.8 MB), so that every damaged copy can go through seven
    commands within the corpus's time budget; the dynamics, the sets and the format are the example's.
    """
    d = yaml.safe_load(example_text)
    d["name"] = "two_regions"
    d["workspace"]["obstacles"] = {"O2": d["workspace"]["obstacles"]["O2"]}
    d["regions"] = {"R1": {"proposition": "p1", "box": [[-4.5, -3.5], [-4.5, -3.5]]},
                    "R2": {"proposition": "p2", "box": [[-4.5, -3.5], [-1.5, -0.5]]}}
    return yaml.safe_dump(d, sort_keys=False, default_flow_style=None)


# ---------------------------------------------------------------- bags
def record_base_bag(folder: Path, abstraction_path: Path, formula: str = SMALL_FORMULA, steps: int = 200) -> Path:
    """A real bag: recorder, controller and plant nodes in one process, on a private Context."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ncs_ltl.ros.common import free_domain_id
    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.ros.plant_node import PlantNode
    from ncs_ltl.ros.recorder_node import RecorderNode

    bag = folder / "base_bag"
    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    executor = SingleThreadedExecutor(context=context)
    ab = Parameter("abstraction", value=str(abstraction_path))
    nodes = []
    try:
        nodes.append(RecorderNode(context=context, parameter_overrides=[Parameter("bag", value=str(bag))]))
        nodes.append(ControllerNode(context=context, parameter_overrides=[ab, Parameter("formula", value=formula)]))
        nodes.append(PlantNode(context=context, parameter_overrides=[ab, Parameter("steps", value=steps)]))
        for n in nodes:
            executor.add_node(n)
        end = time.monotonic() + 120
        while not all(n.done.done() for n in nodes):
            if time.monotonic() > end:
                raise RuntimeError("the base run did not finish in 120 s")
            executor.spin_once(timeout_sec=0.01)
        assert [n.done.result() for n in nodes] == [0, 0, 0]
    finally:
        for n in nodes:
            n.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return bag


def _copy_bag(base: Path, name: str, damage: Callable[[Path], Any] | None = None) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        dest = folder / name
        shutil.copytree(base, dest)
        for f in dest.glob(f"{base.name}_0.mcap"):
            f.rename(dest / f"{name}_0.mcap")
        meta = dest / "metadata.yaml"
        meta.write_text(meta.read_text().replace(f"{base.name}_0.mcap", f"{name}_0.mcap"))
        if damage is not None:
            damage(dest)
        return dest
    return make


def _rewrite_bag(base: Path, name: str, edit: Callable[[list, dict, dict], Any], compression: str = "zstd"
                 ) -> Callable[[Path], Path]:
    """A bag written anew from the base bag's records, after ``edit(messages, attachments, metadata)``.

    ``messages`` is a list of [topic, type, log_time, data] (CDR bytes; edit them with :func:`cdr_edit`).
    """
    def make(folder: Path) -> Path:
        from ncs_ltl.ros.bag import BagWriter, read_bag

        b = read_bag(base)
        msgs = [[m.topic, m.type_name, m.log_time, m.data] for m in b.messages]
        attachments = dict(b.attachments)
        metadata = {k: dict(v) for k, v in b.metadata.items()}
        edit(msgs, attachments, metadata)
        dest = folder / name
        with BagWriter(dest, compression=compression) as w:
            for topic, type_name in b.topics.items():
                w.add_topic(topic, type_name, b.qos.get(topic, []))
            for topic, type_name, _, _ in msgs:
                if topic not in b.topics:
                    w.add_topic(topic, type_name)
            for name_, data in attachments.items():
                w.attach(name_, data, "application/json")
            for topic, _, t, data in msgs:
                w.write(topic, data, t)
            for key, values in metadata.items():
                w.add_metadata(key, values)
        return dest
    return make


def cdr_edit(type_name: str, data: bytes, change: Callable[[Any], Any]) -> bytes:
    """Deserialise a CDR message with rclpy, apply ``change`` to it, serialise it again."""
    from rclpy.serialization import deserialize_message, serialize_message

    from ncs_ltl.ros import messages as M

    msg = deserialize_message(data, M.message_class(type_name))
    change(msg)
    return serialize_message(msg)


def _info_edit(node: str, key: str, value: Any) -> Callable[[list, dict, dict], None]:
    """Set ``key`` to ``value`` (JSON) in every announcement of ``node``."""
    def edit(msgs: list, attachments: dict, metadata: dict) -> None:
        from ncs_ltl.ros import messages as M

        def change(msg: Any) -> None:
            st = msg.status[0]
            if st.name == f"ncs_ltl/{node}":
                for kv in st.values:
                    if kv.key == key:  # "RAW:<text>" is stored as the text itself, anything else as JSON
                        raw_text = isinstance(value, str) and value.startswith("RAW:")
                        kv.value = value[4:] if raw_text else json.dumps(value)
        for m in msgs:
            if m[0] == _T(M.TOPIC_RUN_INFO):
                m[3] = cdr_edit(m[1], m[3], change)
    return edit


def bag_cases(base_bag: Path, seed: int = SEED) -> list[Case]:
    """Bags derived from a real recorded run (:func:`record_base_bag`)."""
    from ncs_ltl.config import scenario_digest
    from ncs_ltl.ros import messages as M

    mcap = base_bag / f"{base_bag.name}_0.mcap"
    size = mcap.stat().st_size
    cases: list[Case] = []

    def copy_(name: str, damage: Callable[[Path], Any], expect: str, needle: str = "") -> None:
        cases.append(Case("bag", name, _copy_bag(base_bag, name, damage), expect, needle))

    def rewrite(name: str, edit: Callable[[list, dict, dict], Any], expect: str, needle: str = "",
                compression: str = "zstd") -> None:
        cases.append(Case("bag", name, _rewrite_bag(base_bag, name, edit, compression), expect, needle))

    def mcap_of(dest: Path) -> Path:
        return dest / f"{dest.name}_0.mcap"

    def meta_bytes(data: bytes) -> Callable[[Path], None]:
        return lambda dest: (dest / "metadata.yaml").write_bytes(data)

    def attachment(change: Callable[[dict], Any] | None = None, text: bytes | None = None
                   ) -> Callable[[list, dict, dict], None]:
        def edit(msgs: list, attachments: dict, metadata: dict) -> None:
            if text is not None:
                attachments["abstraction.json"] = text
                return
            d = json.loads(attachments["abstraction.json"])
            change(d)
            attachments["abstraction.json"] = json.dumps(d).replace('"__NAN__"', "NaN").encode()
        return edit

    def forge_W(d: dict) -> None:
        d["scenario"]["sets"]["W"] = {"linf": 0.5}
        d["scenario_digest"] = scenario_digest(d["scenario"])

    # --- what the issue found
    copy_("metadata_bytes_00_ff", meta_bytes(b"rosbag2_bagfile_information:\n  version: \x00\xff\n"), SAME)
    copy_("mcap_is_a_directory", lambda dest: (mcap_of(dest).rename(dest / "moved.bin"), mcap_of(dest).mkdir()),
          REFUSED, "no .mcap file")
    # --- metadata.yaml damaged: the MCAP file holds the data, the report reads it as it is
    copy_("metadata_missing", lambda dest: (dest / "metadata.yaml").unlink(), SAME)
    copy_("metadata_yaml_bomb", meta_bytes(_bomb_yaml().encode()), SAME)
    copy_("metadata_nesting_900", meta_bytes(json.dumps(_nested(900)).encode()), SAME)
    copy_("metadata_10MB", meta_bytes(b"# " + b"x" * (10 << 20)), SAME)
    copy_("metadata_path_escape", meta_bytes(b"rosbag2_bagfile_information:\n  relative_file_paths: "
                                             b"['../../../../etc/passwd']\n"), SAME)
    copy_("metadata_is_a_directory", lambda dest: ((dest / "metadata.yaml").unlink(),
                                                   (dest / "metadata.yaml").mkdir()), SAME)
    # --- the MCAP file damaged
    copy_("mcap_missing", lambda dest: mcap_of(dest).unlink(), REFUSED, "no .mcap file")
    copy_("mcap_empty", lambda dest: mcap_of(dest).write_bytes(b""), REFUSED, "MCAP")
    copy_("mcap_garbage", lambda dest: mcap_of(dest).write_bytes(random.Random(seed).randbytes(size)), REFUSED,
          "MCAP")
    copy_("mcap_text", lambda dest: mcap_of(dest).write_text("not an mcap file\n"), REFUSED, "MCAP")
    copy_("mcap_fifo", lambda dest: (mcap_of(dest).unlink(), os.mkfifo(mcap_of(dest))), REFUSED, "no .mcap file")
    rng = random.Random(seed)
    for i in range(6):
        cut = rng.randrange(8, size - 1)
        copy_(f"mcap_cut_at_{cut}", lambda dest, c=cut: os.truncate(mcap_of(dest), c), DAMAGED)
    for i in range(3):
        at = rng.randrange(64, size - 64)

        def flip(dest: Path, at: int = at) -> None:
            data = bytearray(mcap_of(dest).read_bytes())
            for j in range(16):
                data[at + j] ^= 0xA5
            mcap_of(dest).write_bytes(bytes(data))
        copy_(f"mcap_bytes_flipped_at_{at}", flip, DAMAGED)
    cases.append(Case("bag", "bag_missing", _special("bag_missing", "missing"), REFUSED, "no such bag"))
    cases.append(Case("bag", "bag_is_fifo", _special("bag_fifo", "fifo"), REFUSED, "neither"))
    # --- the stored abstraction damaged (the gate, from the bag)
    rewrite("abstraction_nan_eps", attachment(lambda d: d["transitions"][0]["samples"][0]["eps"].__setitem__(
        3, "__NAN__")), REFUSED, "NaN")
    rewrite("abstraction_A_B_swapped", attachment(lambda d: d["model"].update(A=d["model"]["B"], B=d["model"]["A"])),
            REFUSED, "certificate")
    rewrite("abstraction_W_forged", attachment(forge_W), REFUSED, "")
    rewrite("abstraction_swapped_fields", attachment(lambda d: d["transitions"][0]["samples"][0].update(
        eps=d["transitions"][0]["samples"][0]["centers"], centers=d["transitions"][0]["samples"][0]["eps"])),
        REFUSED, "centers")
    rewrite("abstraction_not_json", attachment(text=b"\x00\xff not json"), REFUSED, "UTF-8")
    rewrite("abstraction_nesting_900", attachment(text=json.dumps(_nested(900)).encode()), REFUSED, "deep")
    rewrite("abstraction_removed", lambda m, a, md: a.clear(), REFUSED, "holds no abstraction")
    # --- announcements of the wrong type or missing
    rewrite("controller_horizon_text", _info_edit("controller", "horizon", "abc"), REFUSED, "horizon")
    rewrite("controller_horizon_huge", _info_edit("controller", "horizon", 10**9), REFUSED, "horizon")
    rewrite("controller_plan_list", _info_edit("controller", "plan", ["R2", "R1"]), REFUSED, "plan")
    rewrite("controller_plan_unknown_region", _info_edit("controller", "plan", {"prefix": [], "cycle": ["R9"]}),
            REFUSED, "R9")
    rewrite("plant_counters_text", _info_edit("plant", "counters", "many"), REFUSED, "counters")
    rewrite("plant_steps_text", _info_edit("plant", "steps", "800"), REFUSED, "steps")
    rewrite("period_zero", _info_edit("plant", "period_ns", 0), REFUSED, "period")
    rewrite("info_value_deep_json", _info_edit("controller", "formula", "RAW:" + "[" * 5000 + "0" + "]" * 5000),
            DAMAGED)
    rewrite("controller_instances_text", lambda m, a, md: md["ncs_ltl.recording"].update(controller_instances="x"),
            REFUSED, "controller_instances")
    rewrite("controller_announcements_removed", lambda m, a, md: m.__setitem__(slice(None), [
        x for x in m if not (x[0] == _T(M.TOPIC_RUN_INFO) and b"ncs_ltl/controller" in x[3])]), FAILED,
        "no announcement of the run's controller")  # the plant's start still names the plan: checked, but FAILED
    # --- the traffic damaged
    rewrite("truth_step_removed", lambda m, a, md: m.remove(next(
        x for x in m if x[0] == _T(M.TOPIC_GROUND_TRUTH) and _k_of(x) == 50)), REFUSED, "misses step 50")
    rewrite("truth_step_twice", lambda m, a, md: m.append(list(next(  # the same record twice: heard twice, harmless
        x for x in m if x[0] == _T(M.TOPIC_GROUND_TRUTH) and _k_of(x) == 7))), SAME)
    rewrite("truth_step_twice_different", _truth_twice_different, REFUSED, "two different records of step 7")
    rewrite("truth_state_three_entries", lambda m, a, md: _edit_truth(m, 12, lambda msg: setattr(
        msg, "position", list(msg.position) + [0.0])), REFUSED, "misses step 12")
    rewrite("truth_state_moved", lambda m, a, md: _edit_truth(m, 30, lambda msg: setattr(
        msg, "position", [x + 3.0 for x in msg.position])), FAILED, "outside their tube")
    rewrite("truth_state_nan", lambda m, a, md: _edit_truth(m, 40, lambda msg: setattr(
        msg, "position", [float("nan"), 0.0])), REFUSED, "misses step 40")
    rewrite("state_names_garbled", lambda m, a, md: _edit_first(m, _T(M.TOPIC_STATE), lambda msg: setattr(
        msg, "name", ["garbage"] * len(msg.name))), FAILED, "state messages of the plant")  # unbound: not the run's
    rewrite("packet_removed", lambda m, a, md: m.remove(next(x for x in m if x[0] == _T(M.TOPIC_PACKET))), FAILED,
            "packets, the controller sent")
    rewrite("recording_incomplete", lambda m, a, md: md["ncs_ltl.recording"].update(complete="false"), FAILED,
            "closed the bag")
    # --- harmless
    rewrite("rewritten_uncompressed", lambda m, a, md: None, SAME, compression="none")
    rewrite("foreign_topic", lambda m, a, md: m.append(["/foreign/noise", M.TYPE_STATE, m[-1][2] + 1, m[0][3]]), SAME)
    return cases


def _k_of(rec: list) -> int:
    from rclpy.serialization import deserialize_message

    from ncs_ltl.ros import messages as M

    msg = deserialize_message(rec[3], M.message_class(rec[1]))
    return M.state_from_msg(msg, 50_000_000).k


def _truth_twice_different(msgs: list, attachments: dict, metadata: dict) -> None:
    """Step 7's ground truth recorded a second time with another state."""
    from ncs_ltl.ros import messages as M

    rec = list(next(x for x in msgs if x[0] == _T(M.TOPIC_GROUND_TRUTH) and _k_of(x) == 7))
    rec[3] = cdr_edit(rec[1], rec[3], lambda msg: setattr(msg, "position", [x + 0.5 for x in msg.position]))
    msgs.append(rec)


def _edit_truth(msgs: list, k: int, change: Callable[[Any], Any]) -> None:
    from ncs_ltl.ros import messages as M

    for rec in msgs:
        if rec[0] == _T(M.TOPIC_GROUND_TRUTH) and _k_of(rec) == k:
            rec[3] = cdr_edit(rec[1], rec[3], change)
            return
    raise AssertionError(f"no ground truth at k = {k}")


def _edit_first(msgs: list, topic: str, change: Callable[[Any], Any]) -> None:
    rec = next(r for r in msgs if r[0] == topic)
    rec[3] = cdr_edit(rec[1], rec[3], change)
