# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Hostile node parameters: a generated, seeded corpus of bad command lines, each one line and exit status 2.

Every case is a real command line of a node executable (``main(argv)``, the
supervised process and all): missing or broken params files, YAML bombs,
values of the wrong type or out of range, empty values, unknown parameter
names, files that do not exist. All cases run in one helper process (which
forks one supervised node per case), so the corpus costs seconds, not minutes.
Asserted for each: exit status 2, exactly one line on stderr, naming the
parameter (or file) at fault, and no traceback or ``RCLError``; and, for all of
them, no large allocation (the children's peak resident memory).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from ncs_ltl.ros import controller_node, plant_node, recorder_node, replay_node  # noqa: E402
from ncs_ltl.ros.network import free_domain_id  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODULES = {"plant": plant_node, "controller": controller_node, "recorder": recorder_node, "replay": replay_node}
SEED = 20240613

_RUNNER = textwrap.dedent("""
    import importlib, json, os, resource, sys
    sys.path.insert(0, {root!r})
    cases = json.load(open(sys.argv[1]))
    out = []
    for case in cases:
        mod = importlib.import_module("ncs_ltl.ros." + case["node"] + "_node")
        err_path, log_path = sys.argv[2] + ".err", sys.argv[2] + ".log"
        saved = os.dup(1), os.dup(2)
        with open(log_path, "w") as log, open(err_path, "w") as err:
            os.dup2(log.fileno(), 1)
            os.dup2(err.fileno(), 2)
            try:
                rc = mod.main(["ncs-ltl-" + case["node"], *case["argv"]])
            except SystemExit as exc:
                rc = exc.code
            finally:
                sys.stdout.flush(); sys.stderr.flush()
                os.dup2(saved[0], 1); os.dup2(saved[1], 2)
                os.close(saved[0]); os.close(saved[1])
        out.append({{"rc": rc, "stderr": open(err_path).read(), "stdout": open(log_path).read()[-2000:]}})
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    json.dump({{"results": out, "peak_kb": peak_kb}}, open(sys.argv[2], "w"))
""")


def _typo(name: str, rng: np.random.Generator) -> str:
    i = int(rng.integers(0, len(name)))
    kind = int(rng.integers(0, 3))
    if kind == 0:
        return name[:i] + name[i] + name[i:]                       # a doubled letter: formulaa
    if kind == 1 and len(name) > 3:
        return name[:i] + name[i + 1:]                             # a dropped letter
    return name[:i] + "x" + name[i:]                               # a stray letter


def _bad_values(p, rng: np.random.Generator) -> list[tuple[str, str]]:
    """(value text, why) pairs for a parameter, of every kind that applies to its type."""
    out = []
    if isinstance(p.default, bool):
        out.append(("maybe", "a string for a bool"))
        out.append(("3", "an integer for a bool"))
    elif isinstance(p.default, (int, float)):
        out.append(("abc", "a string for a number"))
        if isinstance(p.default, int):
            out.append(("1.5", "a double for an integer"))
        if p.maximum is not None:
            above = float(p.maximum) * 10 + 1
            out.append((repr(above) if isinstance(p.default, float) else str(int(above)), "above the range"))
        if p.minimum is not None:
            out.append(("-1e300" if isinstance(p.default, float) else str(int(p.minimum) - 1 - int(rng.integers(0, 9))),
                        "below the range"))
        if isinstance(p.default, float):
            out.append((".nan", "NaN"))
            out.append(("1e300", "1e300"))
    else:
        if p.choices:
            out.append(("".join(rng.choice(list("abcdefgh"), 6)), "not one of the choices"))
        if p.required:
            out.append(("''", "empty"))
        out.append(("[1, 2]", "a list for a string"))
    return out


def generate_cases(tmp: Path, abstraction: Path, seed: int = SEED) -> list[dict]:
    """The corpus: every node, every kind of bad input (see the module docstring), seeded."""
    rng = np.random.default_rng(seed)
    base = {"plant": ["-p", f"abstraction:={abstraction}", "-p", "match_timeout:=1.0"],
            "controller": ["-p", f"abstraction:={abstraction}", "-p", "match_timeout:=1.0"],
            "recorder": ["-p", "match_timeout:=1.0"],
            "replay": []}
    cases: list[dict] = []

    def add(node, argv, expect, why, positional=()):
        bag = ["-p", f"bag:={tmp / ('bag%d' % len(cases))}"] if node == "recorder" else []
        cases.append({"node": node, "argv": [*positional, "--ros-args", *base[node], *bag, *argv],
                      "expect": expect, "why": why})

    for node, mod in MODULES.items():
        params = list(mod.PARAMS)
        free = [p for p in params if f"{p.name}:=" not in " ".join(base[node]) and p.name != "bag"]
        for p in rng.choice(free, size=min(len(free), 5), replace=False):
            values = _bad_values(p, rng)
            for text, why in [values[i] for i in sorted(rng.choice(len(values), size=min(2, len(values)),
                                                                   replace=False))]:
                add(node, ["-p", f"{p.name}:={text}"], p.name, f"{p.name} {why}")
        for _ in range(2):
            name = _typo(str(rng.choice([p.name for p in params])), rng)
            add(node, ["-p", f"{name}:=1"], name, f"unknown parameter {name}")
    # the issue's own cases
    add("plant", ["-p", "time_scale:=1e300"], "time_scale", "time_scale 1e300")
    add("controller", ["-p", "horizon:=1000000"], "horizon", "horizon 10^6")
    add("controller", ["-p", "formulaa:=phi2"], "formulaa", "a typo of formula")
    add("controller", ["-p", "formula:="], "formula", "-p formula:= (no value)")
    add("recorder", ["-p", "bag:="], "bag", "-p bag:= (no value)")
    add("plant", ["-p", "steps"], "steps", "-p without :=")
    add("recorder", ["-p", f"abstraction:={tmp / 'missing.json'}"], "abstraction", "recorder: no such abstraction")
    add("plant", ["-p", f"abstraction:={tmp / 'missing.json'}"], "abstraction", "plant: no such abstraction")
    add("controller", ["-p", "formula:=G(p1 U"], "formula", "a formula that does not parse")
    add("replay", ["-p", "rate:=0.0"], "rate", "replay rate 0", positional=[str(tmp / "nobag")])
    # params files
    files = {
        "broken.yaml": "/**:\n  ros__parameters:\n    steps: [1, 2\n",
        "bomb.yaml": "a: &a [x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a]\n"
                     "c: &c [*b, *b, *b, *b, *b, *b, *b, *b]\n/**:\n  ros__parameters:\n    steps: 1\n",
        "duplicate.yaml": "/**:\n  ros__parameters:\n    steps: 10\n    steps: 20\n",
        "list.yaml": "- 1\n- 2\n",
        "no_ros_parameters.yaml": "/**:\n  steps: 10\n",
        "unknown.yaml": "/**:\n  ros__parameters:\n    stepz: 10\n",
        "typed.yaml": "/**:\n  ros__parameters:\n    steps: many\n",
        "deep.yaml": "/**:\n  ros__parameters:\n    x: " + "[" * 60 + "]" * 60 + "\n",
        "tag.yaml": "/**:\n  ros__parameters:\n    steps: !!binary aGVsbG8=\n",
        "binary.yaml": "\udcff\udcfe\x00\x01garbage",
        "big.yaml": "/**:\n  ros__parameters:\n    scenario: \"" + "x" * (2 << 20) + "\"\n",
    }
    for name, text in files.items():
        path = tmp / name
        path.write_bytes(text.encode("utf-8", "surrogateescape"))
        node = ["plant", "controller", "recorder"][len(cases) % 3] if name != "typed.yaml" else "plant"
        expect = {"unknown.yaml": "stepz", "typed.yaml": "steps"}.get(name, name)
        add(node, ["--params-file", str(path)], expect, f"params file {name}")
    add("plant", ["--params-file", str(tmp / "missing.yaml")], "missing.yaml", "a missing params file")
    add("controller", ["--params-file"], "--params-file", "--params-file without a path")
    return cases


@pytest.fixture(scope="module")
def corpus(tmp_path_factory, paper_abstraction_path):
    tmp = tmp_path_factory.mktemp("bad_params")
    cases = generate_cases(tmp, paper_abstraction_path)
    (tmp / "cases.json").write_text(json.dumps(cases))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "ROS_DOMAIN_ID": str(free_domain_id()),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    subprocess.run([sys.executable, "-c", _RUNNER.format(root=str(ROOT)), str(tmp / "cases.json"),
                    str(tmp / "results.json")], env=env, cwd=tmp, timeout=600, check=True)
    data = json.loads((tmp / "results.json").read_text())
    return cases, data["results"], data["peak_kb"]


def test_the_corpus_is_generated_and_large_enough(paper_abstraction_path, tmp_path):
    a = generate_cases(tmp_path, paper_abstraction_path)
    b = generate_cases(tmp_path, paper_abstraction_path)
    assert a == b and len(a) >= 40                               # seeded: the same corpus every time
    assert {c["node"] for c in a} == set(MODULES)
    print(f"{len(a)} bad node-parameter cases")


def test_every_bad_parameter_is_one_line_and_exit_2(corpus):
    cases, results, peak_kb = corpus
    assert len(results) == len(cases) >= 40
    failures = []
    for case, res in zip(cases, results):
        err = res["stderr"].strip()
        lines = err.splitlines()
        ok = (res["rc"] == 2 and len(lines) == 1 and lines[0].startswith(f"{case['node']}: error: ")
              and case["expect"] in lines[0] and "Traceback" not in res["stderr"] + res["stdout"]
              and "RCLError" not in err)
        if not ok:
            failures.append(f"{case['why']}: rc {res['rc']}, stderr {err[:300]!r}")
    assert not failures, "\n".join(failures)
    assert peak_kb < 1_500_000, f"a node grew to {peak_kb} kB"   # no giant allocation (horizon 10^6, 1e300, ...)
