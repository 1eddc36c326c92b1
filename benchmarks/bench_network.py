"""Benchmark of the networked system: the 800-step lockstep run and the state -> packet round trip.

Runs plant, controller and recorder as three processes on one ROS domain with
localhost discovery (as the integration test does), ``--runs`` times, and prints:

- the lockstep run from the plant's ``k = 0`` to its last step (target: under 15 s),
  and the same including process start-up, discovery and shut-down;
- the round trip on loopback from the publication of a state message to the
  plant's acceptance of its packet (median and 99th percentile over every
  exchange of every run; target: median under 2 ms);
- for reference, the offline ``simulate`` of the same run (no network).

Every networked run is checked against the offline one (same transmissions).
Usage: ``.venv/bin/python benchmarks/bench_network.py [--runs 3] [--steps 800] [--abstraction FILE]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ncs_ltl.abstraction.system import load_abstraction, save_abstraction  # noqa: E402
from ncs_ltl.config import load_scenario  # noqa: E402
from ncs_ltl.planning import plan  # noqa: E402
from ncs_ltl.ros.bag import load_run  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate  # noqa: E402


def networked_run(abstraction: Path, bag: Path, steps: int, seed: int, domain: int) -> tuple[float, dict]:
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "PYTHONPATH": str(ROOT)}
    common = [sys.executable, "-m"]
    t0 = time.perf_counter()
    procs = [
        subprocess.Popen(common + ["ncs_ltl.ros.recorder_node", "--ros-args", "-p", f"bag:={bag}"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen(common + ["ncs_ltl.ros.controller_node", "--ros-args", "-p", f"abstraction:={abstraction}",
                                   "-p", "formula:=phi1"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        subprocess.Popen(common + ["ncs_ltl.ros.plant_node", "--ros-args", "-p", f"abstraction:={abstraction}",
                                   "-p", f"steps:={steps}", "-p", f"seed:={seed}", "-p", "time_scale:=0.0"], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
    ]
    try:
        codes = [p.wait(timeout=300) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    total = time.perf_counter() - t0
    if any(codes):
        raise SystemExit(f"a node failed (exit codes recorder/controller/plant: {codes})")
    return total, load_run(bag).info("plant", "done")["counters"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--domain", type=int, default=None, help="ROS domain id (default: a free one)")
    ap.add_argument("--abstraction", type=Path, default=None)
    args = ap.parse_args()

    scenario = load_scenario(ROOT / "config" / "paper_example.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        tmpd = Path(tmp)
        if args.abstraction is None:
            from ncs_ltl.abstraction.build import build_abstraction

            path = save_abstraction(build_abstraction(scenario), tmpd / "abstraction.json")
        else:
            path = args.abstraction
        ab = load_abstraction(path, scenario)
        p = plan(ab, PAPER_FORMULAS["phi1"])
        t = time.perf_counter()
        sim = simulate(scenario, ab, p, args.steps, "uniform", args.seed)
        t_sim = time.perf_counter() - t

        from ncs_ltl.ros.common import free_domain_id

        domain = args.domain if args.domain is not None else free_domain_id()
        totals, walls, rtts, tx = [], [], [], []
        for i in range(args.runs):
            total, c = networked_run(path, tmpd / f"bag{i}", args.steps, args.seed, domain)
            run = load_run(tmpd / f"bag{i}")
            if run.comm_steps.tolist() != sim.comm_steps.tolist():
                raise SystemExit(f"run {i}: the networked transmissions differ from the offline run")
            totals.append(total)
            walls.append(c["wall_time_s"])
            tx.append(c["transmissions"])
            rtts.append(c["round_trip_ms"])
        n_rtt = sum(r["n"] for r in rtts)
        med = [r["median"] for r in rtts]
        p99 = [r["p99"] for r in rtts]

    print(f"networked system, phi1, {args.steps} steps, seed {args.seed}, {args.runs} runs, "
          f"{tx[0]} transmissions per run (offline: {sim.transmissions}), {os.cpu_count()} CPUs")
    print(f"{'measure':<52} {'median':>10} {'min':>9} {'max':>9}  target")
    print(f"{'lockstep run, plant k = 0 .. last step [s]':<52} {np.median(walls):>10.3f} {min(walls):>9.3f} "
          f"{max(walls):>9.3f}  < 15 s")
    print(f"{'whole run incl. start-up, discovery, exit [s]':<52} {np.median(totals):>10.3f} {min(totals):>9.3f} "
          f"{max(totals):>9.3f}")
    print(f"{'state -> packet round trip, median per run [ms]':<52} {np.median(med):>10.3f} {min(med):>9.3f} "
          f"{max(med):>9.3f}  median < 2 ms")
    print(f"{'state -> packet round trip, p99 per run [ms]':<52} {np.median(p99):>10.3f} {min(p99):>9.3f} "
          f"{max(p99):>9.3f}")
    print(f"{'offline simulate, same run (no network) [s]':<52} {t_sim:>10.3f}")
    print(f"({n_rtt} round trips in all)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
