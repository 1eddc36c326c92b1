"""Benchmark of the abstraction of the example (paper Section IV; the paper needed 950 s).

Prints, for ``config/paper_example.yaml``:

1. the whole abstraction after imports (``build_abstraction``), best and median
   of ``--repeat`` runs, and the time per pair of the best run;
2. Problem 1 (first stage) of every pair on the same nominal trajectory, solved
   (a) as assembled by the package (scipy.sparse Kronecker products, HiGHS) and
   (b) in a straightforward cvxpy formulation with one constraint per tube step
   and vertex (solved with HiGHS through cvxpy when cvxpy has it, else cvxpy's
   default LP solver), side by side with the ratio and the two optimal values.

Targets on the 2-core machine: whole abstraction <= 1 s, and >= 10x faster than
the cvxpy formulation. Usage: ``.venv/bin/python benchmarks/bench_abstraction.py``.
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
from ncs_ltl.abstraction.tubes import TubeProblem, solve_problem1  # noqa: E402
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.geometry import gauge_matrix  # noqa: E402


def cvxpy_problem1(tp: TubeProblem, solver: str | None):
    """Problem 1 written the straightforward way: one cvxpy constraint per step and vertex."""
    import cvxpy as cp

    L, (p, n), m = tp.L, tp.Zv.shape, tp.B.shape[1]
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(ROOT / "config" / "paper_example.yaml"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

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
    print(f"transition system: {len(ab.transition_system().edges)} transitions")
    print()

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
