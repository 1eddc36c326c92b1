# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl report <bag>``: what a recorded networked run did, checked from the bag alone.

The bag holds one run (the plant run the recorder was bound to) and maybe
foreign traffic: other runs on the same topics, impostor controllers, forged or
unbound messages. The report separates them (:func:`ncs_ltl.ros.bag.load_run`):
everything below is about the run's own messages, and the foreign ones are
listed per source. They never fail the verdict by themselves, and never make a
complete bag incomplete.

From the run's own messages, its nodes' announcements and the abstraction
stored in the bag: the formula and plan *its own* controller (the one the plant
paired with) announced, checked against the abstraction's digest;
transmissions against the periodic scheme and the lower bound of
IMPLEMENTATION-NOTES section 7; whether the bag holds every message the run's
nodes say they sent; ``l*`` statistics; rejections and refusals; the
guarantees of the recorded ground truth re-checked by
:func:`ncs_ltl.simulation.verify_run` (tube containment, obstacles, the outer
set, the trace against the plan and, through Spot, the formula); the realised
disturbances ``w_k = x_{k+1} - A x_k - B u_k`` against ``W``; and the figure with
the communication instants. When a check fails, the report names the cause it
finds: inputs applied that are not the run's controller's (foreign packets
applied, naming the source when one matches), transmissions whose packet is
missing from the bag, late steps, a plant that gave up. With ``--key-file`` the
HMAC tags of an authenticated run are checked too (a message with a bad tag is
foreign). Exit status 0 when every check passes, 1 otherwise.

A run whose task was changed while it ran (issue 12) is split at its switches:
the switch records come from the announcements of the run's own controllers
(those the plant paired with; every other controller's, and other runs', are
never taken as this run's: :func:`ncs_ltl.simulation.switches.recorded_switches`),
and each segment is checked on its own by
:func:`ncs_ltl.simulation.verify_switched_run`: its tubes from its own start,
its trace against its own formula (the last as an infinite run's prefix, the
earlier ones as finished segments that must have followed their plan's word),
the switch at a safe point; then the requests and the segments are tabulated
(:mod:`ncs_ltl.simulation.switches`: transmissions and per-task figures per
segment).
"""

from __future__ import annotations

import argparse
import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ControlError, NcsLtlError


@dataclass(frozen=True)
class BagReport:
    """The report of one bag (see the module docstring); ``ok`` is the verdict."""

    bag: str
    truncated: bool
    complete: bool
    scenario: str
    formula: str
    prefix: tuple[str, ...]
    cycle: tuple[str, ...]
    horizon: int
    steps: int
    disturbance: str
    seed: int
    time_scale: float
    wall_time_s: float | None
    transmissions: int
    periodic: int
    lower_bound: int | None
    state_messages: int
    states_announced: int | None
    resends: int
    l_star: dict[str, float]
    l_star_histogram: dict[int, int]
    rejected: dict[str, dict[str, int]]
    tube_exits: int
    max_tube_violation: float
    obstacle_hits: int
    outer_exits: int
    disturbance_max_excess: float
    trace: tuple[str, ...]
    trace_consistent: bool
    trace_problem: str | None
    accepted: bool | None
    figure: str | None
    problems: tuple[str, ...] = field(default_factory=tuple)
    strategy: str = "interpolation"
    timeouts: int = 0
    late_steps: int = 0
    gave_up: str | None = None
    controller_instances: int = 1
    task: Any = None  # per-task figures (issue 8): a simulation.TaskSummary, see _task_figures
    scene: str = ""  # what the bag's scene markers hold, or that they are missing (issue 11)
    run_id: str = ""
    plant_instances: int = 1
    foreign: dict[str, dict[str, int]] = field(default_factory=dict)
    causes: tuple[str, ...] = field(default_factory=tuple)
    abstraction_sha256: str = ""
    authenticated: bool | None = None
    switches: tuple = ()  # every switch request of the run (SwitchRecord), as its controllers announced them
    segments: tuple = ()  # the plans the run followed, checked (simulation.switches.SegmentRow); () without a switch

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def foreign_total(self) -> int:
        return sum(sum(v.values()) for v in self.foreign.values())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="bag folder (or .mcap file) recorded by the recorder node")
    parser.add_argument("--figure", default=None,
                        help="where to write the figure (default: <bag>_report.png beside the bag folder)")
    parser.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    parser.add_argument("--abstraction", default=None,
                        help="abstraction file to use instead of the one stored in the bag")
    parser.add_argument("--key-file", default=None,
                        help="shared key of an authenticated run: check every message's HMAC tag")
    parser.add_argument("--json", action="store_true", help="print the report as one JSON object")


def _causes(run: Any, X: np.ndarray, U: np.ndarray, comm: np.ndarray, late_steps: int) -> list[str]:
    """Why the run's inputs are not its controller's: foreign packets applied, packets missing from the bag."""
    causes: list[str] = []
    packets = run.packets_by_step()
    missing = [int(k) for k in comm if int(k) not in packets]
    if missing:
        causes.append(f"packets missing from the bag: {len(missing)} transmissions have no packet of the run's "
                      f"controller (first k = {missing[0]})")
    if late_steps or U.shape[0] == 0:
        return causes
    steps = U.shape[0]
    alien: list[int] = []
    for i, k0 in enumerate(comm.tolist()):
        pkt = packets.get(k0)
        if pkt is None:
            continue
        k_end = min(comm[i + 1] if i + 1 < len(comm) else steps, k0 + pkt.l_star, steps)
        for k in range(k0, k_end):
            if not np.array_equal(U[k], pkt.inputs[k - k0]):
                alien.append(k)
                break
    if alien:
        k = alien[0]
        match = next(((p.binding.source if p.binding else "an unbound source") for p in run.foreign_packets
                      if p.k <= k < p.k + p.l_star and np.array_equal(p.inputs[k - p.k], U[k])), None)
        if match is not None:
            causes.append(f"foreign packets applied: the input at k = {k} is the packet of {match}, not the run's "
                          f"controller's ({len(alien)} transmissions affected)")
        else:
            causes.append(f"inputs applied at {len(alien)} transmissions are not the run's controller's "
                          f"(first at k = {k}) and match no packet in the bag")
    return causes


def make_report(bag: str | Path, *, figure: str | Path | None = None, abstraction: str | Path | None = None,
                draw: bool = True, key_file: str | Path | None = None) -> BagReport:
    """Read a bag and check the run in it (see the module docstring)."""
    from ..abstraction.system import from_json_dict, load_abstraction
    from ..config import scenario_from_dict
    from ..control import SelfTriggeredController
    from ..ros.bag import load_run
    from ..simulation import transmission_lower_bound, verify_run

    key = None
    if key_file is not None:
        from ..ros.messages import read_key_file
        from ..ros.params import NodeParameterError

        try:
            key = read_key_file(str(key_file))
        except NodeParameterError as exc:
            raise NcsLtlError(str(exc).replace("parameter 'key_file'", "--key-file")) from None
    run = load_run(bag, key=key)
    _check_announcements(run, bag)
    problems: list[str] = []
    if abstraction is not None:
        ab = load_abstraction(abstraction)
        ab_sha = hashlib.sha256(Path(abstraction).read_bytes()).hexdigest()
    elif run.abstraction_json is not None:
        try:
            ab = from_json_dict(run.abstraction_json)
        except NcsLtlError as exc:
            raise NcsLtlError(f"{bag}: the abstraction stored in the bag: {exc}") from None
        ab_sha = hashlib.sha256(run.bag.attachments["abstraction.json"]).hexdigest()
    else:
        raise NcsLtlError(f"{bag}: the bag holds no abstraction; give one with --abstraction")
    scenario = scenario_from_dict(ab.scenario_raw)
    ab.check_scenario(scenario)
    plant_start = run.info("plant", "start") or {}
    plant_failed = run.info("plant", "failed")  # it gave up after max_resends
    plant_done = run.info("plant", "done") or plant_failed
    ctrl_info = run.controller_info() or (plant_start if plant_start.get("formula") else None)
    if ctrl_info is None:
        raise NcsLtlError(f"{bag}: no announcement of the run's controller in the bag (formula and plan unknown)")
    if run.controller_info() is None:
        problems.append("no announcement of the run's controller in the bag: its formula and plan are read from "
                        "the plant's start announcement, and its counts are unknown")
    if ctrl_info.get("scenario_digest", scenario.digest) != scenario.digest:
        raise NcsLtlError(f"{bag}: the run's controller ran scenario {str(ctrl_info.get('scenario_digest'))[:12]}, "
                          f"the abstraction is for {scenario.digest[:12]}")
    announced_sha = ctrl_info.get("abstraction_sha256") or plant_start.get("abstraction_sha256")
    if announced_sha and announced_sha != ab_sha and not _same_document(run, announced_sha, ab):
        problems.append(f"the run's controller served abstraction {str(announced_sha)[:12]}, the report checks "
                        f"against {ab_sha[:12]}")
    formula = str(ctrl_info.get("formula", ""))
    prefix = tuple(ctrl_info.get("plan", {}).get("prefix", ()))
    cycle = tuple(ctrl_info.get("plan", {}).get("cycle", ()))
    horizon = int(ctrl_info.get("horizon", scenario.horizon))

    X, U = run.trajectory()
    steps = X.shape[0] - 1
    if X.shape[1] != scenario.n or (steps > 0 and U.shape[1] != scenario.m):
        raise NcsLtlError(f"{bag}: the ground truth has {X.shape[1]} states and {U.shape[1]} inputs, the scenario "
                          f"{scenario.n} and {scenario.m}")
    planned_steps = int(plant_start.get("steps", steps))
    if run.bag.truncated:
        problems.append("the recording was cut (the recorder did not finish the bag): the report covers what "
                        "it holds")
    if steps != planned_steps:
        problems.append(f"ground truth ends at k = {steps}, the plant was to run {planned_steps} steps")
    comm = run.comm_steps
    states_announced = None
    if plant_done is not None:
        last_plant = plant_done.get("instance")
        own_last = [s for s in run.states if s.binding is not None and s.binding.plant == last_plant]
        states_announced = int(plant_done.get("counters", {}).get("states_sent", -1))
        if states_announced != len(own_last):
            problems.append(f"the bag holds {len(own_last)} state messages of the plant, it sent {states_announced}")
    else:
        problems.append("no 'done' announcement of the plant: the run did not finish while recording")
    packets_announced = (run.info("controller", "done") or {}).get("counters", {}).get("packets_sent")
    if isinstance(packets_announced, int) and len(run.packets) < packets_announced:
        problems.append(f"the bag holds {len(run.packets)} packets, the controller sent {packets_announced}")
    counters = (plant_done or {}).get("counters", {})
    if plant_failed is not None:
        problems.append(f"the plant gave up: {plant_failed.get('reason', '?')}")
    late_steps = int(counters.get("late_steps", 0))
    if late_steps:
        problems.append(f"{late_steps} steps ran without their packet (late in real time, first at k = "
                        f"{(plant_done or {}).get('first_late_step')}): the guarantee is not certified")
    recording = run.bag.metadata.get("ncs_ltl.recording", {})
    complete = recording.get("complete") == "true"
    if recording and not complete:
        problems.append("the recorder closed the bag before every announced message of the run arrived"
                        + (f" ({recording['problem']})" if recording.get("problem") else ""))
    if run.verified is False:
        problems.append("the run is authenticated and the report was given no key (--key-file): the messages' "
                        "tags are unchecked, so forged messages cannot be told apart")

    packets = run.packets_by_step()
    lstars = np.array([packets[k].l_star for k in comm if k in packets], dtype=int)
    hist = {int(v): int(c) for v, c in zip(*np.unique(lstars, return_counts=True))} if lstars.size else {}
    lstat = ({"mean": float(lstars.mean()), "median": float(np.median(lstars)), "min": int(lstars.min()),
              "max": int(lstars.max())} if lstars.size else {})

    records, segments, switch_problems = _switches(run, formula, prefix, cycle, steps)
    problems.extend(switch_problems)
    rows: tuple = ()
    if len(segments) > 1:
        try:
            check, segment_problems, rows = _check_segments(scenario, ab, segments, X, comm)
        except ControlError as exc:  # segments that cannot be checked (out of order, say): the first plan's check
            problems.append(f"switch history: {exc}")
            segments = segments[:1]
        else:
            problems.extend(segment_problems)
            if check.obstacle_hits or check.outer_exits:
                problems.append(f"{check.obstacle_hits} obstacle hits, {check.outer_exits} exits of the outer set")
    if not rows:
        check = verify_run(scenario, ab, (prefix, cycle), formula or None, X)
        problems.extend(check.problems(formula=f"the formula of its controller, {formula!r}"))

    A, B = scenario.model.A, scenario.model.B
    W = X[1:] - X[:-1] @ A.T - U @ B.T if steps > 0 else np.zeros((0, scenario.n))
    w_excess = float(np.max(W @ scenario.W.H.T - scenario.W.b)) if steps > 0 else -np.inf
    if w_excess > 1e-9:
        problems.append(f"a realised disturbance lies outside W (by {w_excess:.3g}): the plant was not the model")
    causes = _causes(run, X, U, comm, late_steps)
    problems.extend(causes)

    controller = SelfTriggeredController(ab, prefix, cycle, horizon, scenario=scenario)
    if rows:  # each segment starts with a transmission (its switch step): the bound is the sum of the segments'
        bound = sum(transmission_lower_bound(SelfTriggeredController(
            ab, sg.prefix, sg.cycle, horizon, scenario=scenario, start=sg.start), r.stop - 1 - r.step)
            for sg, r in zip(segments, rows))
        task = None  # per segment, in its row
    else:
        bound = transmission_lower_bound(controller, steps)
        task = _task_figures(scenario, controller, X, comm)

    figure_path = None
    from ..ros.viz import bag_figure_data, describe_scene, load_viz  # issue 11: the figure from the markers

    viz = load_viz(run.bag, run.plant_instances, run.controller_instances)  # the run's markers only
    if draw:
        from ..plotting import draw_run_figure

        bag_path = Path(bag)
        figure_path = Path(figure) if figure else bag_path.parent / f"{bag_path.name}_report.png"
        l_comm = [packets[k].l_star if k in packets else -1 for k in comm]
        title = f"{Path(bag).name}: {formula}, {run.transmissions} transmissions over k in [0, {steps}]"
        if rows:  # every segment's tubes, from the abstraction (as the offline figure of a switched run)
            from types import SimpleNamespace

            from ..plotting import run_figure_data

            title = f"{Path(bag).name}: {len(segments)} segments, {run.transmissions} transmissions over k in " \
                    f"[0, {steps}]"
            sim_like = SimpleNamespace(states=X, comm_steps=comm, l_star=np.array(l_comm, dtype=int),
                                       segments=segments, prefix=prefix, cycle=cycle, horizon=horizon)
            draw_run_figure(run_figure_data(scenario, ab, sim_like, title=title), figure_path)
        else:
            draw_run_figure(bag_figure_data(viz, scenario, controller, X, comm, l_comm, title=title), figure_path)

    rejected = {}
    for node, info in (("plant", plant_done), ("controller", run.controller_info())):
        if info is None:
            continue
        c = info.get("counters", {})
        rejected[node] = {**dict(c.get("rejected", {})),
                          "foreign": int(sum(dict(c.get("foreign", {})).values()))}
    return BagReport(
        bag=str(run.bag.path.parent if run.bag.path.parent.joinpath("metadata.yaml").is_file() else run.bag.path),
        truncated=run.bag.truncated, complete=complete, scenario=scenario.name, formula=formula,
        prefix=prefix, cycle=cycle, horizon=horizon, steps=steps,
        strategy=str(ctrl_info.get("strategy", "interpolation")),
        disturbance=str(plant_start.get("disturbance", "")), seed=int(plant_start.get("seed", 0)),
        time_scale=float(plant_start.get("time_scale", 0.0)),
        wall_time_s=(plant_done or {}).get("counters", {}).get("wall_time_s"),
        transmissions=run.transmissions, periodic=steps + 1, lower_bound=bound, state_messages=len(run.states),
        states_announced=states_announced, resends=run.resends, l_star=lstat, l_star_histogram=hist,
        rejected=rejected, tube_exits=check.tube_exits, max_tube_violation=check.max_tube_violation,
        obstacle_hits=check.obstacle_hits, outer_exits=check.outer_exits, disturbance_max_excess=w_excess,
        trace=check.trace, trace_consistent=check.trace_consistent, trace_problem=check.trace_problem,
        accepted=check.accepted, figure=str(figure_path) if figure_path else None, problems=tuple(problems),
        timeouts=int(counters.get("timeouts", 0)), late_steps=late_steps,
        gave_up=str(plant_failed.get("reason", "")) if plant_failed is not None else None,
        controller_instances=len(run.controller_instances), run_id=run.run_id,
        plant_instances=len(run.plant_instances), foreign=run.foreign, causes=tuple(causes),
        abstraction_sha256=ab_sha, authenticated=run.verified, task=task, scene=describe_scene(viz),
        switches=tuple(records), segments=tuple(rows),
    )


def _switches(run: Any, formula: str, prefix: tuple[str, ...], cycle: tuple[str, ...],
              steps: int) -> tuple[list[Any], list[Any], list[str]]:
    """The run's switch records, the segments they make, and what is wrong with them (one line each).

    The records come from the run's own controllers' announcements only.
    """
    from ..simulation.switches import recorded_switches, segments_of

    records, problems = recorded_switches(run.infos, run.controller_instances)
    problems = [f"switch history: {p}" for p in problems]
    late = [r for r in records if r.took_over is not None and r.took_over > steps]
    if late:
        problems.append(f"switch history: request {late[0].request} took over at k = {late[0].took_over}, after the "
                        f"ground truth's last step {steps}")
        records = [r for r in records if r not in late]
    return records, segments_of(formula or None, prefix, cycle, records), problems


def _check_segments(scenario: Any, ab: Any, segments: list[Any], X: np.ndarray,
                    comm: np.ndarray) -> tuple[Any, list[str], tuple[Any, ...]]:
    """The independent check of a switched run (verify_switched_run).

    Returns the run's totals as a RunCheck (the fields the report of a run without switches has), one line per
    problem naming its segment, and the table's rows.
    """
    from ..simulation import RunCheck, run_trace, verify_switched_run
    from ..simulation.switches import segment_rows

    chk = verify_switched_run(scenario, ab, segments, X, comm)
    seg = [s.check for s in chk.segments]
    trace_problem = next((f"segment {s.index}: {s.check.trace_problem}" for s in chk.segments
                          if s.check.trace_problem), None)
    total = RunCheck(steps=X.shape[0], tube_exit_steps=tuple(k for c in seg for k in c.tube_exit_steps),
                     max_tube_violation=max(c.max_tube_violation for c in seg),
                     obstacle_hit_steps=tuple(sorted({k for c in seg for k in c.obstacle_hit_steps})),
                     outer_exit_steps=tuple(sorted({k for c in seg for k in c.outer_exit_steps})),
                     trace=run_trace(X, [(r.name, r.polytope) for r in scenario.regions]),
                     letters_expected=sum(c.letters_expected for c in seg),
                     trace_consistent=all(c.trace_consistent for c in seg), trace_problem=trace_problem,
                     accepted=None if any(c.accepted is None for c in seg) else all(c.accepted for c in seg))
    return total, list(chk.problems), tuple(segment_rows(scenario, chk, X, comm))


def _same_document(run: Any, served_sha: str, ab: Any) -> bool:
    """Whether the abstraction the controller served is ``ab`` written differently.

    The served one is the bag's copy, when its SHA-256 is the announced one; written differently means key order,
    spacing or escapes: the same data, not the same bytes.
    """
    from ..abstraction.system import from_json_dict, to_json_dict

    data = run.bag.attachments.get("abstraction.json")
    if data is None or hashlib.sha256(data).hexdigest() != served_sha or run.abstraction_json is None:
        return False
    try:
        return to_json_dict(from_json_dict(run.abstraction_json)) == to_json_dict(ab)
    except NcsLtlError:
        return False


def _task_figures(scenario: Any, controller: Any, X: np.ndarray, comm: np.ndarray) -> Any:
    """Per-task figures of the recorded run, by the functions of the offline tables (simulation.metrics)."""
    from ..simulation import fit_by_step, stay_limit_of, summarize, task_figures

    sch = controller.schedule
    fig = task_figures([(r.name, r.polytope) for r in scenario.regions], sch.prefix, sch.cycle, X, comm,
                       fit_by_step(controller, X.shape[0] - 1), controller.horizon)
    return summarize([fig], stay_limit_of(scenario, sch.cycle))


def _check_announcements(run: Any, bag: str | Path) -> None:
    """Refuse, in one line, announcements whose fields (as :func:`make_report` reads them) have the wrong type."""
    from .. import limits
    from ..ros.bag import BagError

    def integer(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    def number(v: Any) -> bool:
        return integer(v) or (isinstance(v, float) and np.isfinite(v))

    def names(v: Any) -> bool:
        return isinstance(v, list) and all(isinstance(x, str) for x in v)

    wanted = {
        "plan": (lambda v: isinstance(v, dict) and names(v.get("prefix", [])) and names(v.get("cycle", [])),
                 "a mapping with prefix and cycle lists of region names"),
        "horizon": (lambda v: integer(v) and 1 <= v <= limits.MAX_HORIZON, f"an integer in [1, {limits.MAX_HORIZON}]"),
        "steps": (integer, "an integer"), "seed": (integer, "an integer"), "time_scale": (number, "a number"),
        "counters": (lambda v: isinstance(v, dict) and all(integer(v.get(k, 0)) for k in (
            "states_sent", "late_steps", "timeouts")) and number(v.get("wall_time_s", 0))
            and isinstance(v.get("rejected", {}), dict), "a mapping of counts"),
    }
    for node, event in (("controller", None), ("controller", "done"), ("plant", "start"), ("plant", "done"),
                        ("plant", "failed")):
        info = run.info(node, event) or {}
        for key, (ok, what) in wanted.items():
            if key in info and not ok(info[key]):
                raise BagError(f"{bag}: the {node}'s announcement: {key}: expected {what}, got {str(info[key])[:40]!r}")
    instances = run.bag.metadata.get("ncs_ltl.recording", {}).get("controller_instances", "1")
    if not str(instances or "1").isdigit():
        raise BagError(f"{bag}: the recording metadata: controller_instances is {str(instances)[:40]!r}")


def _rejections(counts: dict[str, int]) -> str:
    bad = {k: v for k, v in counts.items() if v}
    return ", ".join(f"{v} {k}" for k, v in bad.items()) if bad else "none"


def _foreign_lines(foreign: dict[str, dict[str, int]], limit: int = 8) -> list[str]:
    rows = sorted(foreign.items(), key=lambda kv: -sum(kv[1].values()))
    out = [f"{sum(c.values())} from {src} (" + ", ".join(f"{n} on {t}" for t, n in sorted(c.items())) + ")"
           for src, c in rows[:limit]]
    if len(rows) > limit:
        out.append(f"... and {len(rows) - limit} more sources")
    return out


def run(args: argparse.Namespace) -> int:
    from ..simulation import describe_task

    rep = make_report(args.bag, figure=args.figure, abstraction=args.abstraction, draw=not args.no_figure,
                      key_file=getattr(args, "key_file", None))
    if args.json:
        d = asdict(rep)
        d["ok"] = rep.ok
        d["foreign_total"] = rep.foreign_total
        print(json.dumps(d, indent=2, default=float))
        return 0 if rep.ok else 1
    pct = 100.0 * rep.transmissions / rep.periodic
    trace = " ".join(rep.trace[:12]) + (" ..." if len(rep.trace) > 12 else "")
    ls = rep.l_star
    foreign = _foreign_lines(rep.foreign)
    rows = [
        ("bag", f"{rep.bag} ({'cut short' if rep.truncated else 'complete' if rep.complete else 'incomplete'})"),
        ("run", f"{rep.run_id or '?'}: {rep.plant_instances} plant instance{'s' if rep.plant_instances != 1 else ''}"
                f", {rep.controller_instances} controller instance{'s' if rep.controller_instances != 1 else ''}"
                + {True: ", authenticated (tags checked)", False: ", authenticated (tags NOT checked: no key)",
                   None: ""}[rep.authenticated]),
        ("scenario", f"{rep.scenario}, abstraction {rep.abstraction_sha256[:12]}"),
        ("formula", f"{rep.formula}   (announced by the run's own controller)"),
        ("plan", " ".join(rep.prefix) + (" " if rep.prefix else "") + "(" + " ".join(rep.cycle)
         + f")^w   H = {rep.horizon}, packets: {rep.strategy}"),
        ("steps", f"{rep.steps} steps, disturbance {rep.disturbance} (seed {rep.seed}), time scale {rep.time_scale:g}"
                  + (f", {rep.wall_time_s:.2f} s" if rep.wall_time_s is not None else "")),
        ("per task", describe_task(rep.task, rep.cycle[0] if len(set(rep.cycle)) == 1 else "")
         if not rep.segments else f"per segment (below): {len(rep.segments)} segments, "
         f"{len(rep.switches)} switch requests"),
        ("transmissions", f"{rep.transmissions} over k in [0, {rep.steps}]   periodic {rep.periodic} ({pct:.1f} %)"
                          + (f"   lower bound {rep.lower_bound}" if rep.lower_bound is not None else "")),
        ("", f"{rep.state_messages} state messages of the run in the bag, the plant sent "
             f"{rep.states_announced if rep.states_announced is not None else '?'} ({rep.resends} resends, "
             f"{rep.timeouts} timeouts, {rep.late_steps} late steps)"),
        ("l*", (f"mean {ls['mean']:.2f}  median {ls['median']:g}  min {ls['min']}  max {ls['max']}   "
                + "  ".join(f"{k}:{v}" for k, v in rep.l_star_histogram.items())) if ls else "no packets"),
        ("rejected", "; ".join(f"{n}: {_rejections(c)}" for n, c in rep.rejected.items()) or "unknown"),
        ("foreign", (f"{rep.foreign_total} messages not of this run, recorded and set apart: " + foreign[0])
         if foreign else "none"),
        *[("", line) for line in foreign[1:]],
        ("tubes", f"{rep.tube_exits} exits over {rep.steps + 1} steps (max violation {rep.max_tube_violation:.3g})"),
        ("workspace", f"{rep.obstacle_hits} obstacle hits, {rep.outer_exits} outer-set exits; "
                      f"disturbances in W (max excess {rep.disturbance_max_excess:.3g})"),
        ("trace", f"{trace}   {len(rep.trace)} letters, "
                  + ("consistent with the plan" if rep.trace_consistent else f"NOT consistent: {rep.trace_problem}")
                  + {True: "; Spot: satisfies the formula", False: "; Spot: VIOLATES the formula",
                     None: ""}[rep.accepted]),
        ("scene", rep.scene),
        ("figure", rep.figure or "(not drawn)"),
        ("verdict", "OK" if rep.ok else "FAILED: " + "; ".join(rep.problems)),
    ]
    for k, v in rows:
        print(f"{k:<14} {v}")
    if rep.switches:
        from ..simulation.switches import format_request_table, format_segment_table

        print("\ntask switches (requests as the run's controllers announced them; decided at a communication step)")
        print(format_request_table(rep.switches))
        if rep.segments:
            print("\nsegments (each checked on its own: its tubes from its first step, its trace against its formula)")
            print(format_segment_table(rep.segments))
    return 0 if rep.ok else 1
