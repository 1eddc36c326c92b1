# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the abstraction (paper Section IV; the paper needed 950 s for its example).

Prints, side by side in one run:

1. the whole abstraction of ``config/paper_example.yaml`` after imports
   (``build_abstraction``, default workers: every core), best and median of
   ``--repeat`` runs (target: no slower than 0.47 s, the best of 5 before the
   parallel engine, on a quiet machine), and beside it the same example built
   as then (one fixed speed, no shaped nominal, no centred routes), with the
   sends that the default's extra work saves;
2. the other scenarios (``config/double_integrator_4d.yaml``, ``config/grid16.yaml``,
   ``config/open_example.yaml``, ``test/data/scenario_3d.yaml``): build time, pairs
   and stays found, and for the 16-region map the clear-and-holdable pairs found
   (the criterion of ``test/test_scenarios.py``) and the speed-up from 1 to 2
   workers. Targets: the 4-D double integrator in at most 30 s with every pair and
   stay, the 16-region map in at most 12 s, speed-up at least 1.7x;
3. the controller's cost per packet on the 4-D shape (a parallelotope, 16
   vertices) and on the example's box, from closed-loop runs;
4. Problem 1 (first stage) of every pair of the example on the same nominal
   trajectory, solved (a) as assembled by the package (scipy.sparse Kronecker
   products, HiGHS) and (b) in a straightforward cvxpy formulation with one
   constraint per tube step and vertex, side by side with the ratio and the two
   optimal values (target: >= 10x faster than cvxpy).

Usage: ``.venv/bin/python benchmarks/bench_abstraction.py [--repeat 5] [--quick]``
(``--quick`` skips the one-worker run of the 16-region map and the cvxpy table).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ncs_ltl.abstraction.build import build_abstraction, free_space  # noqa: E402
from ncs_ltl.abstraction.parallel import default_workers  # noqa: E402
from ncs_ltl.abstraction.tubes import TubeProblem, solve_problem1  # noqa: E402
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.geometry import gauge_matrix  # noqa: E402


def cvxpy_problem1(tp: TubeProblem, solver: str | None):
    """Problem 1 written the straightforward way: one cvxpy constraint per step and vertex."""
    import cvxpy as cp

    L, p, m = tp.L, tp.Zv.shape[0], tp.B.shape[1]
    eps = cp.Variable(L + 1)
    u = cp.Variable((L * p, m))
    cons = [eps >= 0, eps <= tp.eps_bar]
    for l in range(L):
        for s in range(p):
            x_ls = tp.centers[l] + eps[l] * tp.Zv[s]
            nxt = tp.A @ x_ls + tp.B @ u[l * p + s] - tp.centers[l + 1]
            cons.append(tp.Hz @ nxt <= eps[l + 1] - tp.hW)
            cons.append(tp.U.H @ u[l * p + s] <= tp.U.b)
    for s in range(p):
        cons.append(tp.target.H @ (tp.centers[L] + eps[L] * tp.Zv[s]) <= tp.target.b)
    prob = cp.Problem(cp.Maximize(eps[0]), cons)
    prob.solve(solver=solver)
    return prob.status, float(eps.value[0]) if eps.value is not None else float("nan")


def _table(header, rows) -> None:
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
    print("  ".join(str(h).ljust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))


def _timed_build(scenario, workers=None, engine="process"):
    t0 = time.perf_counter()
    ab = build_abstraction(scenario, workers=workers, engine=engine)
    return time.perf_counter() - t0, ab


def same_job_table(scenario, default_ab, repeat: int) -> None:
    """Section 1, continued: the example built as at the time of the 0.47 s target, beside the default.

    That build had no automatic pace and no shaped nominal (issue 8 added both) and no centred routes: one
    fixed speed, the automatic base speed (``auto_speed``, 0.755 units per second on the example). The
    default spends the difference on fewer sends; the sum of the transitions' lower bounds on sends
    (``transmissions_lower_bound``) shows how many.
    """
    from ncs_ltl.abstraction.trajectory import auto_speed
    from ncs_ltl.config import scenario_from_dict

    v = auto_speed(scenario.model, scenario.U, scenario.abstraction.speed_fraction) / scenario.model.period
    raw = dict(scenario.raw)
    raw["abstraction"] = {**raw.get("abstraction", {}), "nominal_speed": float(v), "shape_nominal": False,
                          "centre_routes": False}
    fixed = scenario_from_dict(raw)
    build_abstraction(fixed)  # warm-up
    runs = []
    for _ in range(repeat):
        dt, ab = _timed_build(fixed)
        runs.append(dt)

    def sends(a) -> int:
        return sum(t.transmissions_lower_bound or 0 for t in a.transitions.values() if t.exists)

    print(f"the same example as built for the 0.47 s target (nominal_speed {v:.3f}, shape_nominal and "
          f"centre_routes off): best {min(runs):.3f} s, median {statistics.median(runs):.3f} s; sends over all "
          f"transitions (lower bounds): {sends(ab)} there, {sends(default_ab)} by default")


def scenarios_table(quick: bool) -> None:
    """Section 2 of the module docstring."""
    sys.path.insert(0, str(ROOT / "test"))
    import yaml
    from test_scenarios import _clear_and_holdable

    rows = []
    cores = default_workers()
    plan = [("double_integrator_4d", ROOT / "config" / "double_integrator_4d.yaml", "<= 30 s, every pair and stay"),
            ("grid16", ROOT / "config" / "grid16.yaml", "<= 12 s, every clear-and-holdable pair"),
            ("open_example", ROOT / "config" / "open_example.yaml", "R4->R2 found"),
            ("3-D", ROOT / "test" / "data" / "scenario_3d.yaml", "")]
    grid_times = {}
    for name, path, target in plan:
        sc = load_scenario(path)
        dt, ab = _timed_build(sc)
        pairs = sum(t.exists for t in ab.transitions.values())
        stays = sum(s.exists for s in ab.self_loops.values())
        inner = sum(s.exists and s.center is not None for s in ab.self_loops.values())
        note = target
        if name == "grid16":
            grid_times[cores] = dt
            good = _clear_and_holdable(yaml.safe_load(path.read_text()))
            found = sum(ab.transitions[g].exists for g in good)
            note = f"{target}; clear-and-holdable found {found} of {len(good)}"
        if name == "open_example":
            note = f"R4->R2 {'found' if ab.transitions[('R4', 'R2')].exists else 'MISSING'}"
        reasons: dict[str, int] = {}
        for t in ab.transitions.values():
            if not t.exists:
                key = t.reason.split(" (")[0] if t.reason else "?"
                reasons[key] = reasons.get(key, 0) + 1
        why = ", ".join(f"{v} {k}" for k, v in sorted(reasons.items(), key=lambda kv: -kv[1])) or "-"
        rows.append((name, f"{sc.n}/{sc.m}", f"{ab.Z_vertices.shape[0]}", cores, f"{dt:.2f}",
                     f"{pairs} of {len(ab.transitions)}", f"{stays} of {len(ab.self_loops)} ({inner} inner)", why,
                     note))
    if not quick:
        sc = load_scenario(ROOT / "config" / "grid16.yaml")
        dt1, _ = _timed_build(sc, workers=1)
        grid_times[1] = dt1
        rows.append(("grid16", "2/2", "4", 1, f"{dt1:.2f}", "", "", "",
                     f"speed-up 1 -> {cores} workers: {dt1 / grid_times[cores]:.2f}x (target >= 1.7x)"))
    _table(("scenario", "n/m", "|Z vertices|", "workers", "build [s]", "pairs", "stays", "missing pairs", "target"),
           rows)


def packet_table() -> None:
    """Section 3 of the module docstring: per-packet controller time on the computed shape and on a box."""
    import numpy as np

    from ncs_ltl.planning import plan
    from ncs_ltl.simulation import simulate

    rows = []
    for name, path, formula in [("double_integrator_4d", ROOT / "config" / "double_integrator_4d.yaml",
                                 "G(F p1 & F p2 & F p3)"),
                                ("paper_example", ROOT / "config" / "paper_example.yaml",
                                 "G(F p1 & F p2 & F p3 & F p4)")]:
        sc = load_scenario(path)
        ab = build_abstraction(sc)
        p = plan(ab, formula)
        run = simulate(sc, ab, p, steps=800, disturbance="uniform", seed=0)
        t = np.asarray(run.packet_times_s) * 1e6
        rows.append((name, f"{ab.Z_vertices.shape[0]}", run.transmissions, f"{np.median(t):.1f}",
                     f"{np.percentile(t, 99):.1f}", f"{np.mean(run.l_star):.2f}"))
    _table(("scenario", "|Z vertices|", "packets (k in [0, 800])", "median [us/packet]", "p99 [us/packet]",
            "mean l*"), rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "config" / "paper_example.yaml"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # tables appear as they are measured

    scenario = load_scenario(args.scenario)
    build_abstraction(scenario)  # warm-up: first-call costs of numpy/scipy/OSQP, not of the method
    runs = []
    best = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        ab = build_abstraction(scenario)
        dt = time.perf_counter() - t0
        runs.append(dt)
        if best is None or dt < best[0]:
            best = (dt, ab)
    assert best is not None
    ab = best[1]
    print(f"whole abstraction of {scenario.name} after imports: best {min(runs):.3f} s, "
          f"median {statistics.median(runs):.3f} s over {args.repeat} runs (paper: 950 s)")
    print(f"transition system: {len(ab.transition_system().edges)} transitions; workers: {default_workers()} "
          f"(process pool); target: <= 0.47 s on a quiet machine")
    same_job_table(scenario, ab, args.repeat)
    print()
    scenarios_table(args.quick)
    print()
    packet_table()
    print()
    if args.quick:
        return 0

    import cvxpy as cp

    solver = "HIGHS" if "HIGHS" in cp.installed_solvers() else None
    Hz = gauge_matrix(scenario.Z)
    hW = scenario.W.support(Hz)
    names = [r.name for r in scenario.regions]
    header = ("pair", "L", "vars", "pair time [s]", "Problem 1 (package) [s]", f"cvxpy ({solver or 'default'}) [s]",
              "ratio", "eps_0 package", "eps_0 cvxpy")
    rows = []
    tot_pkg = tot_cvx = 0.0
    for (src, dst), t in ab.transitions.items():
        if not t.exists:
            rows.append((f"{src}->{dst}", "-", "-", f"{t.time_s:.3f}", "-", "-", "-", "-", t.reason or ""))
            continue
        i, j = names.index(src), names.index(dst)
        free = free_space(scenario, i, j)
        s = t.samples[0]
        tp = TubeProblem(scenario.model.A, scenario.model.B, Hz, scenario.Z.vertices, hW, scenario.U,
                         scenario.regions[j].polytope, s.centers, free.clearance(s.centers))
        t0 = time.perf_counter()
        sol = solve_problem1(tp)
        t_pkg = time.perf_counter() - t0
        t0 = time.perf_counter()
        status, eps0_cvx = cvxpy_problem1(tp, solver)
        t_cvx = time.perf_counter() - t0
        tot_pkg += t_pkg
        tot_cvx += t_cvx
        nvar = (t.L + 1) + t.L * tp.Zv.shape[0] * tp.B.shape[1]
        rows.append((f"{src}->{dst}", str(t.L), str(nvar), f"{t.time_s:.3f}", f"{t_pkg:.4f}", f"{t_cvx:.3f}",
                     f"{t_cvx / t_pkg:.1f}x", f"{sol.eps[0]:.6f}", f"{eps0_cvx:.6f} ({status})"))
    rows.append(("total", "", "", f"{sum(t.time_s for t in ab.transitions.values()):.3f}", f"{tot_pkg:.4f}",
                 f"{tot_cvx:.3f}", f"{tot_cvx / max(tot_pkg, 1e-12):.1f}x", "", ""))
    widths = [max(len(str(r[k])) for r in [header, *rows]) for k in range(len(header))]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("  ".join("-" * w for w in widths))
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
    print()
    print(f"targets: whole abstraction <= 1 s (measured best {min(runs):.3f} s); "
          f"package >= 10x faster than cvxpy on Problem 1 (measured {tot_cvx / max(tot_pkg, 1e-12):.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
