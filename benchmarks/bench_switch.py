# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of task switches (issue 12): re-plan time from the request to its acceptance, and steps to the switch.

Prints three tables:

1. **re-plan**: per switch of a sequence of formulas (the issue's phi1 ->
   phi3 -> phi2 and a few others), on the example (4 regions) and on a
   16-region system: the wall time from the request to its decision
   (``SwitchingController.request``: Spot's checks and translation, the lasso
   search from the start region with the energy-aware cost, and the new
   plan's schedule, with tubes not yet used by the running controller built
   then), median and max over the runs, with the planning part alone beside
   it, against the issue's target of 50 ms (``ok``/``MISSED`` on the max);
2. **to the switch**: from the same runs, the steps from the acceptance to
   the switch (min/median/max; the request is placed at a random step of each
   run, so it lands anywhere along a transition or in a stay), beside the
   length of the longest transition of the old plan (the bound when no tube
   exit occurs), the transmissions of each segment, and the check of every
   run by ``verify_switched_run`` (safe switches, 0 tube exits, 0 trace
   violations per segment);
3. **packets**: controller time per packet, the plain controller against the
   switching one with no request and with a switch pending (the cut scan);
4. **network re-plan** (``--network``): lockstep runs of the three ROS nodes
   as processes, the formula set by a parameter client
   (:func:`ncs_ltl.ros.param_client.run_with_requests`, what ``ros2 param set``
   does): the time from the request to its acceptance at the client (the
   service round trip, the controller's decision included) and at the
   controller alone, the steps from acceptance to the switch; and the flood
   (100 formula changes a second, without waiting for the answers, for the
   whole run) against the same run without requests: the plant's state ->
   packet round trip median, and whether each networked run equals the
   offline one given the same requests.

The 16-region system is this benchmark's own (not a scenario file of the
project): the example's dynamics, sets and outer box without obstacles, and a
4 x 4 grid of 1 x 1 regions centred at +-1.15 and +-3.4 (p1 at the lower
left, row by row); 233 of its 240 transitions and 14 of 16 self-loops exist
(the drift of A at the corners R4 and R13 leaves them without a stay, and a
few routes into them are missing). Its abstraction is built once per run
(53 s on the shared 2-core machine) unless ``--grid-abstraction FILE`` gives a
saved one (``--save-grid FILE`` saves it).

A note on the times: with every transition's tubes precomputed, a process
holds about 100,000 tracked objects on the 16-region system and one full
garbage collection takes about 40 ms; ``gc.freeze()`` after start-up (a
controller node should call it) takes that to 0. This benchmark does not
freeze, so a rare spike in the max column can be a collection.

Usage::

    .venv/bin/python benchmarks/bench_switch.py [--runs 8] [--grid-abstraction FILE] [--no-grid] \
        [--network [--network-runs 3]]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the working tree, not an installed copy

from ncs_ltl.config import load_scenario, scenario_from_dict  # noqa: E402
from ncs_ltl.control import SelfTriggeredController, SwitchingController  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate, verify_switched_run  # noqa: E402
from ncs_ltl.simulation.tables import aligned  # noqa: E402

TARGET_MS = 50.0

EXAMPLE_SEQUENCES = [
    ("phi1", "phi3", "phi2"),
    ("phi2", "phi1"),
    ("phi3", "phi1"),  # the second request comes in the final stay: immediate
    ("phi1", "G(F p1 & F p4)", "F G p1"),
    ("phi2", "F(p4 & F p1) & F G p2", "phi3"),
]
GRID_FORMULAS = {
    "gA": "G(F p1 & F p6 & F p11 & F p16)",
    "gB": "F p7 & F G p10",
    "gC": "G(F p4 & F p13 & F p8)",
    "gD": "F(p16 & F(p1 & F G p11))",
    "gE": "G(F p2 & F p15) & G !p6",
}
GRID_SEQUENCES = [("gA", "gB", "gC"), ("gC", "gD", "gA"), ("gE", "gA", "gB")]


def grid16_scenario(example_path: Path):
    """The benchmark's own 16-region system (see the module docstring)."""
    import yaml

    raw = yaml.safe_load(example_path.read_text())
    raw["name"] = "bench_switch_grid16"
    raw["description"] = "bench_switch: the example's dynamics, a 4 x 4 grid of 1 x 1 regions, no obstacles"
    raw["workspace"] = {"outer": {"box": [[-5, 5], [-5, 5]]}}
    cs = [-3.4, -1.15, 1.15, 3.4]
    raw["regions"] = {f"R{i + 1}": {"proposition": f"p{i + 1}",
                                    "box": [[cs[i % 4] - 0.5, cs[i % 4] + 0.5], [cs[i // 4] - 0.5, cs[i // 4] + 0.5]]}
                      for i in range(16)}
    raw["x0"] = [cs[0], cs[0]]
    return scenario_from_dict(raw)


def _spread(v) -> str:
    v = sorted(int(a) for a in v)
    if not v:
        return "-"
    return str(v[0]) if v[0] == v[-1] else f"{v[0]}/{int(np.median(v))}/{v[-1]}"


def _ms(v) -> str:
    return f"{1e3 * float(np.median(v)):.1f}/{1e3 * float(np.max(v)):.1f}" if len(v) else "-"


def measure(system: str, sc, ab, names: dict[str, str], seq: tuple[str, ...], runs: int, gap: int,
            cost=None) -> tuple[list[list[str]], list[list[str]]]:
    """Run ``seq`` (first formula, then one request per ``gap`` steps at a random offset) ``runs`` times."""
    formulas = [names.get(n, n) for n in seq]
    first = plan(ab, formulas[0], cost)
    steps = gap * len(seq)
    per_switch: list[dict] = [{"decide": [], "plan": [], "to": [], "start": set(), "word": set(), "lmax": set(),
                               "tx": [], "accepted": 0} for _ in seq[1:]]
    checked = ok = 0
    tx_first: list[int] = []
    for run in range(runs):
        rng = np.random.default_rng(run)
        asks = [(i + 1) * gap - int(rng.integers(0, gap // 2)) for i in range(len(seq) - 1)]
        r = simulate(sc, ab, first, steps, "uniform", run, switches=list(zip(asks, formulas[1:])), cost=cost)
        chk = verify_switched_run(sc, ab, r.segments, r.states, r.comm_steps)
        checked += 1
        ok += int(chk.ok and r.outside_packets == 0)
        tx = {s.step: s.transmissions for s in chk.segments}
        tx_first.append(chk.segments[0].transmissions)
        by_request = {s.request: s for s in r.segments if s.request is not None}
        for i, rec in enumerate(r.switches):
            d = per_switch[i]
            d["decide"].append(rec.decide_s)
            t0 = time.perf_counter()
            plan(ab, rec.formula, cost, start=rec.start)
            d["plan"].append(time.perf_counter() - t0)
            d["accepted"] += int(rec.accepted)
            if rec.took_over is not None:
                d["to"].append(rec.took_over - rec.step)
                d["start"].add(rec.start)
                d["word"].add(rec.word())
                d["tx"].append(tx[by_request[rec.request].step])
                old = r.segments[by_request[rec.request].index - 1]
                w = old.prefix + old.cycle
                pairs = [p for p in zip(w, w[1:] + (old.cycle[0],)) if p[0] != p[1]]
                d["lmax"].add(max((ab.transitions[p].L for p in pairs), default=1))
    times, switches = [], []
    label = " -> ".join(seq)
    for i, d in enumerate(per_switch):
        worst = 1e3 * max(d["decide"])
        times.append([system, label, f"{seq[i]} -> {seq[i + 1]}", str(len(d["decide"])), _ms(d["decide"]),
                      _ms(d["plan"]), "ok" if worst <= TARGET_MS else "MISSED"])
        switches.append([system, label, f"{seq[i]} -> {seq[i + 1]}", f"{d['accepted']}/{runs}",
                         "/".join(sorted(d["start"])) or "-", " | ".join(sorted(d["word"])) or "-",
                         _spread(d["to"]), str(max(d["lmax"], default=0)), _spread(d["tx"]),
                         (_spread(tx_first) if i == 0 else ""), f"{ok}/{checked}" if i == 0 else ""])
    return times, switches


def packet_times(sc, ab, repeat: int = 5) -> list[list[str]]:
    """Controller time per packet: the plain and the switching controller, with and without a switch pending.

    The plain controller and the switching one (no request) on the states of an 800-step phi1 run; the
    switching one with a switch pending (safe-point test and cut scan) on the packets between acceptance and
    switch of runs with a phi3 request at k = 50, 250, 450, 650.
    """
    from dataclasses import replace

    pl = plan(ab, PAPER_FORMULAS["phi1"])
    r = simulate(sc, ab, pl, 800, "uniform", 0)
    queries = [(int(k), r.states[k]) for k in r.comm_steps]
    plain = SelfTriggeredController.from_plan(ab, pl, sc.horizon, scenario=sc)
    windows = []
    for c in (50, 250, 450, 650):
        rs = simulate(sc, ab, pl, 1000, "uniform", 0, switches=[(c, PAPER_FORMULAS["phi3"])])
        rec = rs.switches[0]
        windows.append(([replace(rec, took_over=None)],
                        [(int(k), rs.states[k]) for k in rs.comm_steps if rec.step <= k < rec.took_over]))

    def best(cases) -> np.ndarray:
        times = []
        for factory, qs in cases:
            out = np.full(len(qs), np.inf)
            for _ in range(repeat):
                ctrl = factory()
                for i, (k, x) in enumerate(qs):
                    t0 = time.perf_counter()
                    ctrl.packet(k, x)
                    out[i] = min(out[i], time.perf_counter() - t0)
            times.append(out)
        return np.concatenate(times)

    def switching(history=()):
        return lambda: SwitchingController.from_plan(ab, pl, sc.horizon, scenario=sc, history=history)

    rows = []
    for name, cases in (("plain controller", [(lambda: plain, queries)]),
                        ("switching, no request", [(switching(), queries)]),
                        ("switching, a switch pending", [(switching(h), qs) for h, qs in windows])):
        t = best(cases)
        rows.append([name, str(len(t)), f"{1e6 * np.median(t):.0f}", f"{1e6 * np.percentile(t, 99):.0f}",
                     f"{1e6 * t.max():.0f}"])
    return rows


NETWORK_SEQUENCES = {"example": ("phi1", "phi3", "phi2"), "grid16": ("gA", "gB", "gC")}
FLOOD = ["phi2", "G(F p1 & F p3)", "p1 & (", "phi3", "G F p9", "F p4 & F G p1", "F p3 & X p4", "phi1"]


def network_tables(systems: list[tuple], runs: int, gap: int) -> tuple[list[list[str]], list[list[str]]]:
    """Table 4 (see the module docstring): ``systems`` = (name, scenario, abstraction, abstraction file, names)."""
    import tempfile

    from ncs_ltl.ros.bag import load_run
    from ncs_ltl.ros.messages import step_period_ns
    from ncs_ltl.ros.network import NodeGraph, free_domain_id
    from ncs_ltl.ros.param_client import run_with_requests
    from ncs_ltl.simulation.switches import recorded_switches

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    tmp = Path(tempfile.mkdtemp(prefix="bench_switch_net_"))
    replan, flood = [], []

    def one(name, path, sc, steps, formula, requests=(), flooding=()):
        bag = tmp / f"{name}_{len(list(tmp.iterdir()))}"
        with NodeGraph(free_domain_id(), tmp) as g:
            answers, flooded = run_with_requests(g, path, bag, steps, step_period_ns(sc.model.period), requests,
                                                 formula=formula, flood=flooding)
            codes = {n: g.wait(n, 300) for n in ("plant", "controller", "recorder")}
        if any(codes.values()):
            raise RuntimeError(f"{name}: exit codes {codes} (logs in {tmp})")
        run = load_run(bag)
        records, problems = recorded_switches(run.infos, run.controller_instances)
        return answers, flooded, run, records

    def same_offline(sc, ab, formula, steps, run, records) -> bool:
        sim = simulate(sc, ab, plan(ab, formula), steps, "uniform", 0,
                       switches=[r.as_request() for r in records if r.accepted])
        return run.comm_steps.tolist() == sim.comm_steps.tolist() and np.array_equal(run.trajectory()[0], sim.states)

    for system, sc, ab, path, names in systems:
        seq = NETWORK_SEQUENCES["grid16" if system.startswith("grid16") else "example"]
        formulas = [names.get(n, n) for n in seq]
        steps = gap * len(seq) - 100
        rtt, dec, to, equal = [[] for _ in seq[1:]], [[] for _ in seq[1:]], [[] for _ in seq[1:]], 0
        for _ in range(runs):
            answers, _, run, records = one(system.split()[0], path, sc, steps, formulas[0],
                                           [(gap * (i + 1) - 200, f) for i, f in enumerate(formulas[1:])])
            equal += int(same_offline(sc, ab, formulas[0], steps, run, records))
            for i, (a, rec) in enumerate(zip(answers, records)):
                rtt[i].append(a.round_trip_s)
                dec[i].append(rec.decide_s)
                if rec.took_over is not None:
                    to[i].append(rec.took_over - rec.step)
        for i in range(len(seq) - 1):
            worst = 1e3 * max(rtt[i])
            replan.append([system, f"{seq[i]} -> {seq[i + 1]}", f"{gap * (i + 1) - 200}", str(len(rtt[i])),
                           _ms(rtt[i]), _ms(dec[i]), _spread(to[i]), "ok" if worst <= TARGET_MS else "MISSED",
                           f"{equal}/{runs}" if i == 0 else ""])
        if not system.startswith("grid16"):
            got = {"no requests": ([], [], [], 0), "flood, 100 changes/s": ([], [], [], 0)}
            for _ in range(runs):  # alternating, so that both see the same load of the shared machine
                for label, flooding in (("no requests", ()), ("flood, 100 changes/s", FLOOD)):
                    meds, p99s, sent, eq = got[label]
                    _, flooded, run, records = one(system, path, sc, 1600, formulas[0], flooding=flooding)
                    c = run.info("plant", "done")["counters"]["round_trip_ms"]
                    meds.append(c["median"])
                    p99s.append(c["p99"])
                    sent.append(len(flooded))
                    got[label] = (meds, p99s, sent, eq + int(same_offline(sc, ab, formulas[0], 1600, run, records)))
            for label, (meds, p99s, sent, eq) in got.items():
                flood.append([system, label, str(runs), f"{np.median(meds):.3f}", f"{min(meds):.3f}",
                              f"{max(meds):.3f}", f"{np.median(p99s):.3f}", _spread(sent), f"{eq}/{runs}"])
    return replan, flood


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="runs per sequence (seeds 0..runs-1)")
    ap.add_argument("--gap", type=int, default=700, help="steps between requests (each at a random offset)")
    ap.add_argument("--abstraction", help="the example's abstraction file (built when omitted)")
    ap.add_argument("--grid-abstraction", help="the 16-region system's abstraction file (built when omitted)")
    ap.add_argument("--save-grid", help="save the 16-region abstraction built here to this file")
    ap.add_argument("--no-grid", action="store_true", help="skip the 16-region system")
    ap.add_argument("--network", action="store_true", help="also table 4: the ROS nodes as processes")
    ap.add_argument("--network-runs", type=int, default=3, help="networked runs per row of table 4")
    ap.add_argument("--network-only", action="store_true", help="only table 4")
    args = ap.parse_args(argv)
    from ncs_ltl.abstraction.build import build_abstraction
    from ncs_ltl.abstraction.system import load_abstraction, save_abstraction

    example = ROOT / "config" / "paper_example.yaml"
    sc = load_scenario(example)
    ab = load_abstraction(args.abstraction, sc) if args.abstraction else build_abstraction(sc)
    systems = [("example", sc, ab, PAPER_FORMULAS, EXAMPLE_SEQUENCES)]
    if not args.no_grid:
        gsc = grid16_scenario(example)
        if args.grid_abstraction:
            gab = load_abstraction(args.grid_abstraction, gsc)
        else:
            t0 = time.perf_counter()
            print("building the 16-region abstraction ...", file=sys.stderr)
            gab = build_abstraction(gsc)
            print(f"... {time.perf_counter() - t0:.0f} s", file=sys.stderr)
            if args.save_grid:
                save_abstraction(gab, args.save_grid)
        ts = gab.transition_system()
        n_tr = sum(1 for a, b in ts.edges if a != b)
        n_loop = sum(1 for a, b in ts.edges if a == b)
        systems.append((f"grid16 ({n_tr} tr., {n_loop} loops)", gsc, gab, GRID_FORMULAS, GRID_SEQUENCES))
    if args.network or args.network_only:
        import tempfile

        files = []
        for i, (name, s, a, names, _) in enumerate(systems):
            given = args.abstraction if i == 0 else args.grid_abstraction
            if not given:
                given = str(Path(tempfile.mkdtemp(prefix="bench_switch_ab_")) / "abstraction.json")
                save_abstraction(a, given)
            files.append((name, s, a, given, names))
        replan, flood = network_tables(files, args.network_runs, args.gap)
        print(f"4a. network re-plan: lockstep runs of the ROS nodes, the formula set by a parameter client at the "
              f"'asked k' ({args.network_runs} runs; ms median/max; 'client' = request -> acceptance at the client, "
              f"'controller' = the decision alone; target {TARGET_MS:.0f} ms on the client's max)")
        print(aligned(["system", "switch", "asked k", "requests", "client ms", "controller ms", "steps to switch",
                       "target", "= offline"], replan, left=2))
        print("\n4b. flood: 100 formula changes a second for the whole 1,600-step lockstep run (answers not waited "
              "for), against the same run without requests: the plant's state -> packet round trip (ms)")
        print(aligned(["system", "requests", "runs", "median", "min of medians", "max of medians", "p99",
                       "sent", "= offline"], flood, left=2))
        if args.network_only:
            return 0
        print()
    t_rows, s_rows = [], []
    for name, s, a, names, seqs in systems:
        for seq in seqs:
            t, w = measure(name, s, a, names, seq, args.runs, args.gap)
            t_rows += t
            s_rows += w
    print(f"1. re-plan time from the request to its acceptance (ms, median/max over {args.runs} runs; "
          f"target {TARGET_MS:.0f} ms on the max; 'plan' = Spot + lasso search alone, the rest is the new "
          f"schedule)")
    print(aligned(["system", "sequence", "switch", "requests", "decide ms", "plan ms", "target"], t_rows, left=3))
    print(f"\n2. steps from acceptance to the switch (min/median/max over the runs; requests at random steps, "
          f"{args.gap} steps apart), transmissions per segment, and every run checked by verify_switched_run")
    print(aligned(["system", "sequence", "switch", "accepted", "from", "new plan", "to switch", "longest L",
                   "tx new seg.", "tx first seg.", "runs OK"], s_rows, left=6))
    print("\n3. controller time per packet on the example (us, best of 5 per packet; see packet_times)")
    print(aligned(["controller", "packets", "median", "p99", "max"], packet_times(sc, ab), left=1))
    print("\n" + "; ".join(f"{k} = {v}" for k, v in {**PAPER_FORMULAS, **GRID_FORMULAS}.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
