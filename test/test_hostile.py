# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The hostile-input corpus (issue 13): every damaged file through every command that reads it.

:mod:`hostile_corpus` generates (seeded) the damaged scenarios, abstraction
files and bags; each case says what a correct outcome is. Here every case is
run through:

- scenarios: ``abstract`` (the slow build only for the harmless cases marked
  ``build``), ``simulate --abstraction <the example's>``, ``demo --scenario``
  (a fixed quarter of the refused cases: it reads the file as ``abstract``
  does, and on a good file it would run the whole pipeline) and the plant
  node's load path (``scenario`` parameter);
- abstraction files: ``certify``, ``plan``, ``simulate --abstraction``,
  ``report <bag> --abstraction``, ``network`` (which refuses before starting a
  node) and the controller and plant nodes' load path;
- bags: ``report`` and the replay node's load path.

The commands run in this process (``ncs_ltl.cli.main`` with stdout and stderr
captured), the nodes on a private rclpy Context; a few cases also go through
real subprocesses, where stderr is the process's. Every run has a deadline of
10 s (SIGALRM); the builds of valid scenarios, which are real work, get 120 s.
A correct outcome is, per case (see :mod:`hostile_corpus`): exactly one line
``ncs-ltl: error: ...`` with exit status 2; for an uncertifiable abstraction
``certify`` exit 1 naming the failed check; for a damaged bag a FAILED verdict
(exit 1); for a harmless change the same results as the unchanged input.
The counts are printed for the issue's note.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
import traceback
import zlib
from collections import Counter, defaultdict
from pathlib import Path

import pytest

import hostile_corpus as H
from ncs_ltl import cli
from ncs_ltl.errors import NcsLtlError

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEADLINE_S = 10.0
BUILD_DEADLINE_S = 120.0
SIM = ["--spec", "phi1", "--steps", "60"]


class _Deadline(Exception):
    pass


@contextlib.contextmanager
def deadline(seconds: float):
    def alarm(signum, frame):
        raise _Deadline(f"still running after {seconds:g} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


class Outcome:
    """What one command did with one input."""

    def __init__(self, rc, out: str, err: str, seconds: float, crash: str = ""):
        self.rc, self.out, self.err, self.seconds, self.crash = rc, out, err, seconds, crash

    @property
    def error_line(self) -> str | None:
        """The one error line, or None when stderr is not exactly one ``ncs-ltl: error:`` line."""
        lines = self.err.strip().splitlines()
        if self.rc == 2 and len(lines) == 1 and lines[0].startswith("ncs-ltl: error: ") and not self.crash:
            return lines[0]
        return None

    def __repr__(self) -> str:
        tail = (self.crash or self.err).strip().splitlines()[-3:]
        return f"rc={self.rc} after {self.seconds:.2f} s: {' | '.join(tail)[:400]}"


def run_cli(argv: list[str], limit: float = DEADLINE_S) -> Outcome:
    out, err = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    crash = ""
    rc = None
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), deadline(limit):
            rc = cli.main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    except BaseException:  # noqa: BLE001 - a traceback (or the deadline) is what this test looks for
        crash = traceback.format_exc()
    return Outcome(rc, out.getvalue(), err.getvalue(), time.monotonic() - t0, crash)


def run_node(context, cls, overrides: list) -> Outcome:
    """A node's load path: build it (that is where it reads its files), then destroy it."""
    t0 = time.monotonic()
    try:
        with deadline(DEADLINE_S):
            node = cls(context=context, parameter_overrides=overrides)
    except NcsLtlError as exc:  # run_node prints exactly this, as "<node>: error: <exc>", and exits 2
        msg = str(exc)
        return Outcome(2, "", "" if "\n" in msg else f"ncs-ltl: error: {msg}\n", time.monotonic() - t0,
                       crash=msg if "\n" in msg else "")
    except BaseException:  # noqa: BLE001
        return Outcome(None, "", "", time.monotonic() - t0, traceback.format_exc())
    info = {"plan": (getattr(node, "prefix", None), getattr(node, "cycle", None)),
            "scenario": getattr(getattr(node, "scenario", None), "digest", None)}
    node.destroy_node()
    return Outcome(0, json.dumps(info), "", time.monotonic() - t0)


def _json(out: str, drop: tuple[str, ...] = ()) -> object:
    d = json.loads(out)
    if isinstance(d, list):
        return [{k: v for k, v in r.items() if k not in drop} for r in d]
    return {k: v for k, v in d.items() if k not in drop}


# ---------------------------------------------------------------- the bases
@pytest.fixture(scope="module")
def world(tmp_path_factory, paper_abstraction_path, paper_example_path):
    """The valid inputs, what every command gives on them, and a private rclpy Context for the nodes.

    Scenario cases derive from the example (simulated with its abstraction); abstraction and bag cases from
    the two-region cut of it (:func:`hostile_corpus.small_scenario_text`), built and recorded here.
    """
    from ncs_ltl.abstraction.build import build_abstraction
    from ncs_ltl.abstraction.system import save_abstraction
    from ncs_ltl.config import load_scenario

    base = tmp_path_factory.mktemp("hostile_base")
    small = base / "two_regions.yaml"
    small.write_text(H.small_scenario_text(paper_example_path.read_text()))
    small_ab = save_abstraction(build_abstraction(load_scenario(small)), base / "two_regions.abstraction.json")
    bag = H.record_base_bag(base, small_ab)
    w = {"scenario": paper_example_path, "scenario_abstraction": paper_abstraction_path, "small_scenario": small,
         "abstraction": small_ab, "bag": bag, "dir": base}
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from ncs_ltl.ros.common import free_domain_id

    context = Context()
    rclpy.init(context=context, domain_id=free_domain_id())
    w["context"] = context
    w["ref"] = {}
    yield w
    rclpy.try_shutdown(context=context)


def commands(kind: str, path: Path, w: dict, case: H.Case | None, out: Path) -> dict[str, callable]:
    """The commands (and node load paths) that read a file of this kind, as thunks returning an Outcome."""
    from ncs_ltl.ros.controller_node import ControllerNode
    from ncs_ltl.ros.plant_node import PlantNode
    from ncs_ltl.ros.replay_node import ReplayNode

    p = str(path)
    ctx = w["context"]
    if kind == "scenario":
        cmds = {
            "simulate": lambda: run_cli(["simulate", p, "--abstraction", str(w["scenario_abstraction"]), *SIM,
                                         "--json", str(out / "sim.json")]),
            "plant node": lambda: run_node(ctx, PlantNode, [Parameter("scenario", value=p),
                                                            Parameter("abstraction", value="")]),
        }
        if case is not None and (case.expect != H.SAME or case.build):
            cmds["abstract"] = lambda: run_cli(["abstract", p, "-o", str(out / "ab.json"), "--no-progress"],
                                               BUILD_DEADLINE_S if case.build else DEADLINE_S)
        if case is not None and case.expect != H.SAME and zlib.crc32(case.name.encode()) % 4 == 0:
            cmds["demo"] = lambda: run_cli(["demo", "--scenario", p, "--out", str(out / "demo"), "--no-network",
                                            "--steps", "10"])
        return cmds
    if kind == "abstraction":
        ab = Parameter("abstraction", value=p)
        cmds = {
            "certify": lambda: run_cli(["certify", p]),
            "plan": lambda: run_cli(["plan", p, "--spec", H.SMALL_FORMULA, "--json"]),
            "simulate": lambda: run_cli(["simulate", str(w["small_scenario"]), "--abstraction", p, "--spec",
                                         H.SMALL_FORMULA, "--steps", "60", "--json", str(out / "sim.json")]),
            "report": lambda: run_cli(["report", str(w["bag"]), "--abstraction", p, "--no-figure", "--json"]),
            "controller node": lambda: run_node(ctx, ControllerNode, [ab, Parameter("formula", value=H.SMALL_FORMULA)]),
            "plant node": lambda: run_node(ctx, PlantNode, [ab]),
        }
        if case is not None and case.expect != H.SAME:  # on a good file it would start three processes
            cmds["network"] = lambda: run_cli(["network", p, "--formula", H.SMALL_FORMULA,
                                               "--bag", str(out / "net_bag"), "--steps", "10"])
        return cmds
    return {
        "report": lambda: run_cli(["report", p, "--no-figure", "--json"]),
        "replay node": lambda: run_node(ctx, ReplayNode, [Parameter("bag", value=p)]),
    }


def reference(kind: str, w: dict) -> dict[str, Outcome]:
    """What the commands give on the unchanged input (the measure of a harmless change)."""
    if kind not in w["ref"]:
        out = w["dir"] / f"ref_{kind}"
        out.mkdir()
        base = {"scenario": w["scenario"], "abstraction": w["abstraction"], "bag": w["bag"]}[kind]
        got = {name: thunk() for name, thunk in commands(kind, base, w, None, out).items()}
        for name, o in got.items():
            assert o.rc == 0, f"{kind} reference, {name}: {o}"
        if "simulate" in got:
            got["simulate"].out = (out / "sim.json").read_text()
        w["ref"][kind] = got
    return w["ref"][kind]


# ---------------------------------------------------------------- judging
#: The needles of bag cases whose MCAP file cannot be read: the replay node must refuse those too.
_FILE_LEVEL = ("no .mcap file", "MCAP", "no such bag", "neither")


def judge(case: H.Case, name: str, o: Outcome, w: dict, out: Path) -> tuple[str, str | None]:
    """``(label, problem)``: the outcome's class for the counts, and what is wrong with it (None if correct)."""
    if o.crash:
        return "crash", f"traceback or deadline: {o.crash.strip().splitlines()[-1][:300]}"
    if o.seconds > DEADLINE_S and not (case.build and name == "abstract"):
        return "slow", f"took {o.seconds:.1f} s"
    line = o.error_line
    if name == "replay node" and o.rc == 0 and case.needle not in _FILE_LEVEL:
        # The player republishes what a readable bag holds, damaged announcements or abstraction included:
        # it checks nothing, so reading the bag is all that can go wrong.
        return "ok", None
    if case.expect == H.REFUSED or (case.expect == H.UNCERTIFIED and name != "certify"):
        if line is None:
            return "wrong", f"expected one error line and exit 2, got {o!r}"
        needle = case.needle if case.expect == H.REFUSED else "fails its certificate"
        if needle and needle not in line:
            return "error", f"error line does not mention {needle!r}: {line}"
        return "error", None
    if case.expect == H.UNCERTIFIED:  # certify itself
        fails = [x for x in o.out.splitlines() if x.startswith("FAIL")]
        if o.rc != 1 or "certificate FAILED" not in o.out or not fails:
            return "wrong", f"certify: expected exit 1 and FAIL lines, got {o!r} {o.out[-200:]}"
        if case.needle and not any(case.needle in x for x in fails):
            return "verdict", f"certify: no FAIL line mentions {case.needle!r}: {fails[:3]}"
        return "verdict", None
    if case.expect in (H.DAMAGED, H.FAILED):
        if line is not None and case.expect == H.DAMAGED:
            return "error", None
        verdict = json.loads(o.out) if o.rc == 1 and o.out.strip().startswith("{") else None
        if (o.rc == 0 and case.expect == H.DAMAGED and name == "report" and name in reference(case.kind, w)
                and _json(o.out, ("bag",)) == _json(reference(case.kind, w)[name].out, ("bag",))):
            return "same", None  # the damage hit bytes no reader looks at (a skipped record): the same report
        if verdict is None or verdict.get("ok") is not False:
            return "wrong", f"expected a FAILED verdict (exit 1), got {o!r} {o.out[:200]}"
        problems = "; ".join(verdict["problems"])
        if case.needle and case.needle not in problems:
            return "verdict", f"the verdict does not name {case.needle!r}: {problems[:300]}"
        return "verdict", None
    # SAME
    if o.rc != 0:
        return "wrong", f"a harmless change was refused: {o!r}"
    ref = reference(case.kind, w)
    if name == "abstract":
        got = json.loads((out / "ab.json").read_text())
        want = json.loads(Path(w["scenario_abstraction"]).read_text())
        return ("same", None) if got == want else ("wrong", "abstract built a different abstraction")
    if name not in ref:
        return "same", None
    if name == "simulate":
        got = _json((out / "sim.json").read_text(), ("loop_time_s",))
        want = _json(ref[name].out, ("loop_time_s",))
    elif name == "report":
        skip = ("bag", "abstraction_sha256")  # the SHA-256 of the file given: its bytes differ
        got, want = _json(o.out, skip), _json(ref[name].out, skip)
    elif name == "plan":
        got, want = _json(o.out, ("time_s",)), _json(ref[name].out, ("time_s",))
    elif name == "certify":
        got, want = o.out.splitlines()[:-1], ref[name].out.splitlines()[:-1]
    else:
        got, want = o.out, ref[name].out
    return ("same", None) if got == want else ("wrong", f"{name} differs from the unchanged input's")


def run_corpus(cases: list[H.Case], w: dict) -> tuple[Counter, list[str]]:
    counts: Counter = Counter()
    problems: list[str] = []
    for i, case in enumerate(cases):
        folder = w["dir"] / case.kind / f"{i:03d}"
        folder.mkdir(parents=True)
        path = case.make(folder)
        counts[(case.kind, "inputs")] += 1
        slowest = 0.0
        for name, thunk in commands(case.kind, path, w, case, folder).items():
            o = thunk()
            slowest = max(slowest, o.seconds)
            w.setdefault("times", Counter())[(case.kind, name)] += o.seconds
            label, problem = judge(case, name, o, w, folder)
            counts[(case.kind, label)] += 1
            if problem:
                problems.append(f"{case.kind}/{case.name} [{name}]: {problem}")
        counts[(case.kind, "slowest_s")] = max(counts[(case.kind, "slowest_s")], round(slowest, 2))
    return counts, problems


def print_counts(counts: Counter, cases: list[H.Case], wall: float) -> None:
    kinds = ("scenario", "abstraction", "bag")
    expects = defaultdict(Counter)
    for c in cases:
        expects[c.kind][c.expect] += 1
    print(f"\nhostile corpus (seed {H.SEED}): {len(cases)} inputs, {wall:.1f} s")
    print(f"{'kind':<12} {'inputs':>6} {'runs':>5} {'1-line err':>10} {'FAILED ok':>9} {'same ok':>7} {'ok':>4} "
          f"{'wrong':>5} {'crash':>5} {'slow':>4} {'slowest':>8}  expected")
    for k in kinds:
        runs = sum(v for (kk, lab), v in counts.items() if kk == k and lab not in ("inputs", "slowest_s"))
        print(f"{k:<12} {counts[(k, 'inputs')]:>6} {runs:>5} {counts[(k, 'error')]:>10} {counts[(k, 'verdict')]:>9} "
              f"{counts[(k, 'same')]:>7} {counts[(k, 'ok')]:>4} {counts[(k, 'wrong')]:>5} {counts[(k, 'crash')]:>5} "
              f"{counts[(k, 'slow')]:>4} "
              f"{counts[(k, 'slowest_s')]:>7.2f}s  " + ", ".join(f"{v} {e}" for e, v in sorted(expects[k].items())))


# ---------------------------------------------------------------- the tests
def test_hostile_corpus(world, capsys):
    """0 tracebacks, 0 runs past 10 s, 0 wrong outcomes over the whole corpus; the counts are printed."""
    w = world
    cases = (H.scenario_cases(Path(w["scenario"]).read_text())
             + H.abstraction_cases(json.loads(Path(w["abstraction"]).read_text()))
             + H.bag_cases(w["bag"]))
    assert len(cases) >= 150
    t0 = time.monotonic()
    counts, problems = run_corpus(cases, w)
    with capsys.disabled():
        print_counts(counts, cases, time.monotonic() - t0)
        print("seconds per command: " + ", ".join(f"{k}/{n} {v:.1f}" for (k, n), v in sorted(w["times"].items())))
    assert not problems, f"{len(problems)} wrong outcomes:\n" + "\n".join(problems[:60])


def _subprocess(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    from ncs_ltl.ros.common import free_domain_id

    env = {**os.environ, "PYTHONPATH": str(ROOT), "ROS_DOMAIN_ID": str(free_domain_id()),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=120)


def test_real_processes_print_one_line(world, tmp_path):
    """The same refusals through real processes (the CLI and a node's main), where stderr is the process's."""
    w = world
    by_name = {(c.kind, c.name): c for c in (H.scenario_cases(Path(w["scenario"]).read_text())
                                             + H.abstraction_cases(json.loads(Path(w["abstraction"]).read_text()))
                                             + H.bag_cases(w["bag"]))}
    runs = [
        (("scenario", "yaml_bomb"), lambda p: ["-m", "ncs_ltl.cli", "abstract", str(p), "-o", "x.json"], "ncs-ltl"),
        (("abstraction", "W_forged_digest_recomputed"), lambda p: ["-m", "ncs_ltl.cli", "certify", str(p)], None),
        (("abstraction", "exists_text"),
         lambda p: ["-m", "ncs_ltl.ros.controller_node", "--ros-args", "-p", f"abstraction:={p}"], "controller"),
        (("bag", "mcap_is_a_directory"), lambda p: ["-m", "ncs_ltl.cli", "report", str(p)], "ncs-ltl"),
    ]
    for i, (key, argv, prog) in enumerate(runs):
        folder = tmp_path / str(i)
        folder.mkdir()
        path = by_name[key].make(folder)
        proc = _subprocess(argv(path), folder)
        if prog is None:  # certify of an uncertifiable file: exit 1 and the failed checks on stdout
            assert proc.returncode == 1 and "certificate FAILED" in proc.stdout, (key, proc.stdout, proc.stderr)
            continue
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and lines[-1].startswith(f"{prog}: error: "), (key, proc.stderr)
        assert "Traceback" not in proc.stderr, (key, proc.stderr)
        errors = [x for x in lines if ": error: " in x]
        assert len(errors) == 1 and (prog != "ncs-ltl" or len(lines) == 1), (key, proc.stderr)
