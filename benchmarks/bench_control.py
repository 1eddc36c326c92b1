"""Benchmark of the self-triggered controller and the closed loop on the paper's example.

Prints three tables:

1. controller time per packet (median, 99th percentile, max) over the packets
   of real closed-loop runs, re-timed in a tight loop; and the 800-step closed
   loop (targets: median < 100 us, p99 < 1 ms, loop < 0.1 s);
2. the transmission table of the paper's three formulas (uniform and
   adversarial disturbance, several seeds) beside the paper's counts and the
   lower bound of IMPLEMENTATION-NOTES section 7;
3. where the transmissions happen: per plan pair, its length, tube sizes, the
   sends made there and the lower bound's sends there;
4. the paper's packets (vertex interpolation) against the optimised ones
   (:mod:`ncs_ltl.control.optimized`, same trigger test) and the lower bound:
   transmissions per formula and disturbance over several seeds, per-packet
   time (median / p99 / max, re-timed best of ``--repeat``), LPs per packet and
   what stops each optimised packet (``H`` reached, or no inputs reach one step
   more; "at bound": packets whose ``l*`` equals the reach-set limit of the bound).

Usage::

    .venv/bin/python benchmarks/bench_control.py [--abstraction FILE] [--seeds 5] [--repeat 5]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the working tree, not an installed copy

from ncs_ltl.abstraction.system import load_abstraction  # noqa: E402
from ncs_ltl.config import load_scenario
from ncs_ltl.control import SelfTriggeredController
from ncs_ltl.planning import plan as make_plan
from ncs_ltl.simulation import (PAPER_FORMULAS, format_table, max_silent_steps, simulate, transmission_lower_bound,
                                transmission_table)


def _spread(v) -> str:
    v = sorted(int(a) for a in v)
    return str(v[0]) if v[0] == v[-1] else f"{v[0]}/{int(np.median(v))}/{v[-1]}"

def _packet_times(ctrl: SelfTriggeredController, queries: list[tuple[int, np.ndarray]], repeat: int) -> np.ndarray:
    """Per-query best-of-``repeat`` time of ``ctrl.packet`` (seconds)."""
    clock = time.perf_counter
    best = np.full(len(queries), np.inf)
    for _ in range(repeat):
        for i, (k, x) in enumerate(queries):
            t0 = clock()
            ctrl.packet(k, x)
            dt = clock() - t0
            if dt < best[i]:
                best[i] = dt
    return best


def timing_table(scenario, abstraction, repeat: int) -> str:
    rows = []
    for name, formula in PAPER_FORMULAS.items():
        pl = make_plan(abstraction, formula)
        ctrl = SelfTriggeredController.from_plan(abstraction, pl, scenario.horizon, scenario=scenario)
        for dist in ("uniform", "adversarial"):
            loops, queries = [], []
            for seed in range(5):
                r = simulate(scenario, abstraction, pl, 800, dist, seed, controller=ctrl)
                loops.append(r.loop_time_s)
                queries += [(int(k), r.states[k]) for k in r.comm_steps]
            t = _packet_times(ctrl, queries, repeat) * 1e6
            once = np.concatenate([simulate(scenario, abstraction, pl, 800, dist, s, controller=ctrl).packet_times_s
                                   for s in range(2)]) * 1e6
            rows.append((name, dist, len(queries), np.median(t), np.percentile(t, 99), t.max(),
                         np.median(once), np.percentile(once, 99), np.median(loops) * 1e3, np.max(loops) * 1e3))
    head = ("formula", "disturbance", "packets", "median us", "p99 us", "max us", "in-loop median us",
            "in-loop p99 us", "loop 800 ms (median)", "loop max ms")
    lines = ["  ".join(head)]
    for r in rows:
        lines.append(f"{r[0]:<7}  {r[1]:<11}  {r[2]:>7}  {r[3]:>9.1f}  {r[4]:>6.1f}  {r[5]:>6.1f}  {r[6]:>17.1f}  "
                     f"{r[7]:>14.1f}  {r[8]:>20.1f}  {r[9]:>11.1f}")
    return "\n".join(lines)


def pair_table(scenario, abstraction, seeds: int) -> str:
    """Sends per plan pair (first pass through the plan), tube sizes, and the bound's share."""
    lines = [f"{'formula':<7}  {'pair':<9}  {'L':>4}  {'eps min':>7}  {'eps med':>7}  {'steps fit W_1 only':>18}  "
             f"{'sends (uniform, mean)':>21}  {'sends (adversarial, mean)':>25}"]
    for name, formula in PAPER_FORMULAS.items():
        pl = make_plan(abstraction, formula)
        ctrl = SelfTriggeredController.from_plan(abstraction, pl, scenario.horizon, scenario=scenario)
        sch = ctrl.schedule
        fit = max_silent_steps(ctrl)
        runs = {d: [simulate(scenario, abstraction, pl, 800, d, s, controller=ctrl) for s in range(seeds)]
                for d in ("uniform", "adversarial")}
        for j, p in enumerate(sch.pairs):
            lo, hi = int(sch.offsets[j]), int(sch.offsets[j + 1])
            if p.is_stay:
                hi = 800 + 1  # the final stay lasts to the end of the run
                eps_min = eps_med = float("nan")
                label = f"{p.source} stay"
            else:
                eps = abstraction.transitions[(p.source, p.target)].samples[0].eps
                eps_min, eps_med = float(eps.min()), float(np.median(eps))
                label = f"{p.source}-{p.target}"
            ks = np.arange(lo, min(hi, 801))
            only1 = int(np.sum(fit[[sch.index(int(k)) for k in ks]] <= 1)) if ks.size else 0
            sends = {d: np.mean([np.count_nonzero((r.comm_steps >= lo) & (r.comm_steps < hi)) for r in rs])
                     for d, rs in runs.items()}
            lines.append(f"{name:<7}  {label:<9}  {hi - lo if not p.is_stay else 0:>4}  {eps_min:>7.2f}  "
                         f"{eps_med:>7.2f}  {only1:>18}  {sends['uniform']:>21.1f}  {sends['adversarial']:>25.1f}")
    return "\n".join(lines)


def strategy_table(scenario, abstraction, seeds: int, repeat: int) -> str:
    """Paper vs optimised packets vs the lower bound (see the module docstring, table 4)."""
    head = ("formula", "disturbance", "seeds", "paper tx", "optimized tx", "bound", "paper med/p99 us",
            "opt med/p99/max us", "LPs/packet", "stop: H/tubes/paper", "at bound")
    body = []
    for name, formula in PAPER_FORMULAS.items():
        pl = make_plan(abstraction, formula)
        paper = SelfTriggeredController.from_plan(abstraction, pl, scenario.horizon, scenario=scenario)
        opt = SelfTriggeredController.from_plan(abstraction, pl, scenario.horizon, scenario=scenario,
                                                strategy="optimized")
        lb = transmission_lower_bound(paper, 800)
        fit = max_silent_steps(paper)
        sch = paper.schedule
        for dist in ("uniform", "adversarial"):
            tx0, tx1, q0, q1 = [], [], [], []
            for seed in range(seeds):
                r0 = simulate(scenario, abstraction, pl, 800, dist, seed, controller=paper)
                r1 = simulate(scenario, abstraction, pl, 800, dist, seed, controller=opt)
                tx0.append(r0.transmissions)
                tx1.append(r1.transmissions)
                q0 += [(int(k), r0.states[k]) for k in r0.comm_steps]
                q1 += [(int(k), r1.states[k]) for k in r1.comm_steps]
            t0 = _packet_times(paper, q0, repeat) * 1e6
            t1 = _packet_times(opt, q1, repeat) * 1e6
            info = [opt.optimizer.solve(k, x) for k, x in q1]
            stops = {key: sum(i.limit == key for i in info) for key in ("horizon", "tubes", "paper")}
            at_bound = 0
            for (k, _), i in zip(q1, info):
                reach = 0  # the largest l with W_j fitting (centred) in the tube at k + j for all j <= l
                while reach < sch.horizon and fit[sch.index(k + reach + 1)] >= reach + 1:
                    reach += 1
                at_bound += i.packet.l_star >= reach
            body.append((name, dist, str(seeds), _spread(tx0), _spread(tx1), str(lb),
                         f"{np.median(t0):.0f}/{np.percentile(t0, 99):.0f}",
                         f"{np.median(t1):.0f}/{np.percentile(t1, 99):.0f}/{t1.max():.0f}",
                         f"{np.mean([i.lps for i in info]):.2f}",
                         f"{stops['horizon']}/{stops['tubes']}/{stops['paper']}", f"{at_bound}/{len(info)}"))
    widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) if i < 2 else h.rjust(w) for i, (h, w) in enumerate(zip(head, widths)))]
    lines += ["  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(b, widths))) for b in body]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "config" / "paper_example.yaml"))
    ap.add_argument("--abstraction", help="saved abstraction (built when omitted)")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=5, help="timing repetitions per packet (best of)")
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    if args.abstraction:
        abstraction = load_abstraction(args.abstraction, scenario)
    else:
        from ncs_ltl.abstraction.build import build_abstraction

        t0 = time.perf_counter()
        abstraction = build_abstraction(scenario)
        print(f"abstraction built in {time.perf_counter() - t0:.1f} s")

    print("\n== controller time per packet and the 800-step closed loop (H = %d) ==" % scenario.horizon)
    print(timing_table(scenario, abstraction, args.repeat))

    print(f"\n== transmissions over k in [0, 800], {args.seeds} seeds (min/median/max) ==")
    t0 = time.perf_counter()
    rows = transmission_table(scenario, abstraction, list(PAPER_FORMULAS), ("uniform", "adversarial"),
                              tuple(range(args.seeds)))
    print(format_table(rows))
    print(f"({time.perf_counter() - t0:.1f} s for the table)")

    print(f"\n== paper packets vs optimised packets vs the lower bound, k in [0, 800], {args.seeds} seeds ==")
    t0 = time.perf_counter()
    print(strategy_table(scenario, abstraction, args.seeds, max(1, min(args.repeat, 3))))
    print(f"({time.perf_counter() - t0:.1f} s for the table)")

    print("\n== where the transmissions happen (first pass through each plan pair) ==")
    print(pair_table(scenario, abstraction, min(args.seeds, 3)))
    for name, formula in PAPER_FORMULAS.items():
        pl = make_plan(abstraction, formula)
        for H in (5, 10, 20):
            ctrl = SelfTriggeredController.from_plan(abstraction, pl, H, scenario=scenario)
            r = simulate(scenario, abstraction, pl, 800, "uniform", 0, H, controller=ctrl)
            ro = simulate(scenario, abstraction, pl, 800, "uniform", 0, H, strategy="optimized")
            print(f"{name} H={H:>2}: {r.transmissions} transmissions, optimised {ro.transmissions} "
                  f"(bound {transmission_lower_bound(ctrl, 800)})")


if __name__ == "__main__":
    main()
