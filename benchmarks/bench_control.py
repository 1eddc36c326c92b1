# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the self-triggered controller on the paper's example: energy per task first (issue 8).

Prints, in this order:

1. **per task** (H = 10, uniform disturbance, 5 seeds, 4,000 steps, one run of
   this script): per lap of the plan's cycle (completed laps, steps per lap,
   transmissions per lap with min/median/max over laps and seeds, the lower
   bound per lap on the same tubes, steps per transmission) or, for a final
   stay, the steps and sends until it begins and the sends per 100 steps in
   it beside its limit. Rows per formula: the default plan (least
   transmissions per lap) with the paper's and the optimised packets; the
   comparison rows of the same run: the hop-shortest plan (the paper's) at
   the scenario's default nominal speed, the periodic scheme, and H = 20.
   Every run is re-checked by ``verify_run`` (tube exits, obstacle hits,
   trace violations, summed per row);
2. the issue's targets, each ``ok`` or ``MISSED``, from the rows above;
3. the paper's count over the window ``k in [0, 800]`` of the same runs;
4. (unless ``--no-timing``) controller time per packet and the 800-step
   closed loop; the paper's against the optimised packets at 800 steps, with
   LPs per packet and what stops each optimised packet.

``--nominal-speed V`` rebuilds the abstraction with ``abstraction.nominal_speed``
set to V for the default-plan, periodic and H = 20 rows (the hop-shortest row
stays at the scenario's own speed); ``--scenario`` another scenario.

Usage::

    .venv/bin/python benchmarks/bench_control.py [--abstraction FILE] [--seeds 5] [--steps 4000] [--no-timing]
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
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.control import SelfTriggeredController  # noqa: E402
from ncs_ltl.planning import plan as make_plan  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, max_silent_steps, simulate, transmission_lower_bound  # noqa: E402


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


# ---------------------------------------------------------------- energy per task (issue 8)
def run_rows(scenario, abstraction, hop_scenario, hop_abstraction, seeds, steps, horizon_far=20):
    """Every configuration of table 1 over the seeds: a dict per row with its summary and guarantees."""
    from ncs_ltl.simulation import fit_by_step, stay_limit_of, summarize, task_figures, verify_run

    rows = []
    regions = [(r.name, r.polytope) for r in scenario.regions]
    for name, formula in PAPER_FORMULAS.items():
        best = make_plan(abstraction, formula)            # the default: least transmissions per lap
        hop = make_plan(hop_abstraction, formula, "hops")  # the paper's shortest, at the default speed
        configs = [("default", best, scenario, abstraction, "interpolation", scenario.horizon, False),
                   ("default", best, scenario, abstraction, "optimized", scenario.horizon, False),
                   ("hop-shortest, default speed", hop, hop_scenario, hop_abstraction, "interpolation",
                    hop_scenario.horizon, False),
                   ("hop-shortest, default speed", hop, hop_scenario, hop_abstraction, "optimized",
                    hop_scenario.horizon, False),
                   ("periodic", best, scenario, abstraction, "interpolation", 1, True),
                   (f"H = {horizon_far}", best, scenario, abstraction, "interpolation", horizon_far, False),
                   (f"H = {horizon_far}", best, scenario, abstraction, "optimized", horizon_far, False)]
        for label, pl, sc, ab, strategy, H, periodic in configs:
            ctrl = SelfTriggeredController.from_plan(ab, pl, H, scenario=sc, strategy=strategy)
            fit = fit_by_step(ctrl, steps)
            figs, window, exits, hits, viol = [], [], 0, 0, 0
            for seed in seeds:
                r = simulate(sc, ab, pl, steps, "uniform", seed, H, controller=ctrl, periodic=periodic)
                chk = verify_run(sc, ab, pl, formula, r.states)
                exits, hits = exits + chk.tube_exits + chk.outer_exits, hits + chk.obstacle_hits
                viol += chk.trace_violations + r.outside_packets
                figs.append(task_figures(regions, pl.prefix, pl.cycle, r.states, r.comm_steps, fit, H))
                window.append(r.transmissions_until(800))
            rows.append({"name": name, "label": label, "plan": pl.word(), "cost": pl.cost, "strategy": strategy,
                         "H": H, "task": summarize(figs, stay_limit_of(sc, pl.cycle)), "window": window,
                         "exits": exits, "hits": hits, "violations": viol, "periodic": periodic,
                         "speed": sc.abstraction.nominal_speed})
    return rows


def _num(x, spec=".1f") -> str:
    return "-" if x is None else format(x, spec)


def _trip(t) -> str:
    return "-" if t is None else (str(t[0]) if t[0] == t[2] else "/".join(map(str, t)))


def task_table(rows, seeds: int) -> str:
    from ncs_ltl.simulation.tables import aligned

    laps = [r for r in rows if r["task"].kind == "laps"]
    stays = [r for r in rows if r["task"].kind == "stay"]
    out = []

    def common(r):
        return [r["name"], r["label"], r["plan"], "periodic" if r["periodic"] else r["strategy"], str(r["H"])]

    def guar(r):
        return [str(r["exits"]), str(r["hits"]), str(r["violations"])]

    head0 = ["formula", "rows", "plan", "packets", "H"]
    tail = ["tube exits", "obstacle hits", "trace viol."]
    if laps:
        head = head0 + ["laps", "steps/lap", "tx/lap min/med/max", "tx/lap", "bound/lap", "steps/tx"] + tail
        body = [common(r) + [str(t.laps), _num(t.steps_per_lap, ".0f"), _trip(t.transmissions_per_lap),
                             _num(t.transmissions_per_lap_mean), _num(t.lower_bound_per_lap),
                             _num(t.steps_per_transmission, ".2f")] + guar(r)
                for r in laps for t in [r["task"]]]
        out.append(aligned(head, body, left=4))
    if stays:
        head = head0 + ["stay from k", "tx before", "tx/100 in stay", "limit/100"] + tail
        body = [common(r) + [_trip(t.stay_step), _trip(t.transmissions_before), _num(t.stay_rate),
                             _num(t.stay_limit_rate)] + guar(r) for r in stays for t in [r["task"]]]
        out.append(aligned(head, body, left=4))
    return "\n\n".join(out)


def target_table(rows, open_rows=None) -> str:
    """The issue's targets against the default rows (both strategies), each ok or MISSED."""
    from ncs_ltl.simulation.tables import aligned

    def row(name, strategy):
        return next(r for r in rows if r["name"] == name and r["label"] == "default" and r["strategy"] == strategy)

    body = []
    for strategy in ("interpolation", "optimized"):
        for name, tx_max, steps_max in (("phi1", 80, 400), ("phi2", 40, 160)):
            t = row(name, strategy)["task"]
            ok = (t.transmissions_per_lap_mean is not None and t.transmissions_per_lap_mean <= tx_max
                  and t.steps_per_lap <= steps_max)
            body.append([name, strategy, f"<= {tx_max} tx/lap at <= {steps_max} steps/lap",
                         f"{_num(t.transmissions_per_lap_mean)} tx/lap at {_num(t.steps_per_lap, '.0f')} steps/lap",
                         "ok" if ok else "MISSED"])
        t = row("phi3", strategy)["task"]
        ok = (t.stay_step is not None and t.stay_reached == t.runs and t.stay_step[2] <= 120
              and t.transmissions_before[2] <= 35)
        body.append(["phi3", strategy, "stay within 120 steps after <= 35 tx",
                     f"stay from k = {_trip(t.stay_step)} after {_trip(t.transmissions_before)} tx",
                     "ok" if ok else "MISSED"])
        ok = t.stay_rate is not None and abs(t.stay_rate - t.stay_limit_rate) <= 0.1 * t.stay_limit_rate
        body.append(["phi3", strategy, "stay rate within 10 % of its limit",
                     f"{_num(t.stay_rate)} per 100 steps, limit {_num(t.stay_limit_rate)}", "ok" if ok else "MISSED"])
        t = row("phi1", strategy)["task"]
        ok = t.steps_per_transmission is not None and t.steps_per_transmission >= 5
        body.append(["phi1", strategy, "steps per transmission >= 5 (example)",
                     _num(t.steps_per_transmission, ".2f"), "ok" if ok else "MISSED"])
        if open_rows is not None:
            t = next(r for r in open_rows if r["name"] == "phi1" and r["label"] == "default"
                     and r["strategy"] == strategy)["task"]
            ok = t.steps_per_transmission is not None and t.steps_per_transmission >= 8
            body.append(["phi1", strategy, "steps per transmission >= 8 (open_example)",
                         _num(t.steps_per_transmission, ".2f"), "ok" if ok else "MISSED"])
        else:
            body.append(["phi1", strategy, "steps per transmission >= 8 (open_example)",
                         "not run: config/open_example.yaml is not in this tree", "-"])
    ok = all(r["exits"] == r["hits"] == r["violations"] == 0 for r in rows + (open_rows or []))
    body.append(["all", "all", "0 tube exits, obstacle hits, trace violations", "summed over every run above",
                 "ok" if ok else "MISSED"])
    return aligned(["formula", "packets", "target", "measured", "verdict"], body, left=4)


def window_table(rows) -> str:
    from ncs_ltl.simulation import PAPER_TRANSMISSIONS
    from ncs_ltl.simulation.tables import aligned

    body = [[r["name"], r["label"], r["plan"], "periodic" if r["periodic"] else r["strategy"], str(r["H"]),
             _spread(r["window"]), str(PAPER_TRANSMISSIONS[r["name"]]) if r["H"] == 10 and not r["periodic"] else "-"]
            for r in rows]
    return aligned(["formula", "rows", "plan", "packets", "H", "tx[0,800] min/med/max", "paper"], body, left=4)


def with_speed(scenario, speed: float):
    """The scenario with ``abstraction.nominal_speed`` overridden (a new digest: its own abstraction)."""
    import json as _json

    from ncs_ltl.config import scenario_from_dict

    raw = _json.loads(_json.dumps(scenario.raw))
    raw.setdefault("abstraction", {})["nominal_speed"] = float(speed)
    return scenario_from_dict(raw)


def main() -> None:
    from ncs_ltl.abstraction.build import build_abstraction

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "config" / "paper_example.yaml"))
    ap.add_argument("--abstraction", help="saved abstraction of the scenario (built when omitted)")
    ap.add_argument("--nominal-speed", type=float, default=None,
                    help="rebuild with this abstraction.nominal_speed for the default, periodic and H = 20 rows")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--repeat", type=int, default=5, help="timing repetitions per packet (best of)")
    ap.add_argument("--no-timing", action="store_true", help="skip the timing tables (4)")
    args = ap.parse_args()
    scenario = load_scenario(args.scenario)
    t0 = time.perf_counter()
    base = load_abstraction(args.abstraction, scenario) if args.abstraction else build_abstraction(scenario)
    sc, ab = scenario, base
    if args.nominal_speed is not None:
        sc = with_speed(scenario, args.nominal_speed)
        ab = build_abstraction(sc)
    print(f"abstraction(s) ready in {time.perf_counter() - t0:.1f} s")
    seeds = tuple(range(args.seeds))

    speed = "automatic" if not sc.abstraction.nominal_speed else f"{sc.abstraction.nominal_speed:g}"
    print(f"\n== 1. per task: H = {sc.horizon} (and comparison rows), uniform, {args.seeds} seeds, k in [0, "
          f"{args.steps}], nominal speed {speed}; guarantees summed over the seeds ==")
    t0 = time.perf_counter()
    rows = run_rows(sc, ab, scenario, base, seeds, args.steps)
    print(task_table(rows, args.seeds))
    print(f"({time.perf_counter() - t0:.1f} s for the table; the machine may be shared)")
    open_rows = None
    open_path = ROOT / "config" / "open_example.yaml"
    if open_path.is_file():
        osc = load_scenario(open_path)
        if args.nominal_speed is not None:
            osc = with_speed(osc, args.nominal_speed)
        oab = build_abstraction(osc)
        print(f"\n== 1b. per task on {open_path.name} ==")
        open_rows = run_rows(osc, oab, osc, oab, seeds, args.steps)
        print(task_table(open_rows, args.seeds))

    print("\n== 2. the issue's targets (default rows) ==")
    print(target_table(rows, open_rows))

    print("\n== 3. the paper's window k in [0, 800], the same runs ==")
    print(window_table(rows))

    if args.no_timing:
        return
    print("\n== 4a. controller time per packet and the 800-step closed loop (H = %d) ==" % sc.horizon)
    print(timing_table(sc, ab, args.repeat))
    print(f"\n== 4b. paper packets vs optimised packets vs the lower bound, k in [0, 800], {args.seeds} seeds ==")
    t0 = time.perf_counter()
    print(strategy_table(sc, ab, args.seeds, max(1, min(args.repeat, 3))))
    print(f"({time.perf_counter() - t0:.1f} s for the table)")


if __name__ == "__main__":
    main()
