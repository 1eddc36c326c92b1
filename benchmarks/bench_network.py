# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Benchmark of the networked system: the 800-step lockstep run and the state -> packet round trip.

Runs plant, controller and recorder as three processes on one ROS domain with
localhost discovery through :func:`ncs_ltl.ros.network.run_network` (as the
integration test does), ``--runs`` times, and prints:

- the lockstep run from the plant's ``k = 0`` to its last step (target: under 15 s),
  and the same including process start-up, discovery and shut-down;
- the round trip on loopback from the publication of a state message to the
  plant's acceptance of its packet (median and 99th percentile over every
  exchange of every run; target: median under 2 ms);
- the same run over a lossy link (``--drop``, default 10 % of states and of
  packets lost, seeded; the plant's 50 ms timeout and resend recover):
  run time, transmissions, resends and timeouts;
- the same run authenticated (a shared key: an HMAC-SHA256 tag on every
  message, checked by plant, controller and recorder): run time and round trip;
- the same run with the visualisation off (plant and controller
  ``visualization: false``: no scene, path, markers, position; issue 11),
  run alternately with the ones above, and the cost of the visualisation
  (target: at most 20 % slower with it on);
- for reference, the offline ``simulate`` of the same run (no network).

Every networked run is checked against the offline one (same transmissions).
Usage: ``.venv/bin/python benchmarks/bench_network.py [--runs 3] [--steps 800] [--abstraction FILE] [--viz-only]``
(``--viz-only``: only the rows with the visualisation on and off).
"""

from __future__ import annotations

import argparse
import os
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
from ncs_ltl.ros.network import free_domain_id, run_network  # noqa: E402
from ncs_ltl.simulation import PAPER_FORMULAS, simulate  # noqa: E402


def networked_run(abstraction: Path, bag: Path, steps: int, seed: int, domain: int,
                  drop: float = 0.0, key_file: Path | None = None, viz: bool = True) -> tuple[float, dict]:
    """One run through :func:`ncs_ltl.ros.network.run_network`; ``drop`` = fraction lost each way (seeded)."""
    extra: dict = {"plant": {}, "controller": {}}
    if drop:
        extra = {"plant": {"drop_packets": drop, "drop_seed": seed, "packet_timeout": 0.05},
                 "controller": {"drop_states": drop, "drop_seed": seed + 1}}
    if not viz:
        extra["plant"]["visualization"] = extra["controller"]["visualization"] = False
    net = run_network(abstraction, "phi1", bag=bag, steps=steps, seed=seed, domain_id=domain, extra_params=extra,
                      logdir=bag.parent / f"{bag.name}_logs", key_file=key_file)
    key = key_file.read_bytes().strip() if key_file else None
    return net.wall_time_s, load_run(bag, key=key).info("plant", "done")["counters"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--domain", type=int, default=None, help="ROS domain id (default: a free one)")
    ap.add_argument("--abstraction", type=Path, default=None)
    ap.add_argument("--drop", type=float, default=0.1, help="loss of the lossy-link rows, each way (default 0.1)")
    ap.add_argument("--viz-only", action="store_true", help="only the visualisation on / off rows")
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

        domain = args.domain if args.domain is not None else free_domain_id()
        totals, walls, rtts, tx = [], [], [], []
        off_walls, off_totals = [], []
        for i in range(args.runs):
            total, c = networked_run(path, tmpd / f"noviz{i}", args.steps, args.seed, domain, viz=False)
            if load_run(tmpd / f"noviz{i}").comm_steps.tolist() != sim.comm_steps.tolist():
                raise SystemExit(f"run {i} without visualisation: the transmissions differ from the offline run")
            off_walls.append(c["wall_time_s"])
            off_totals.append(total)
            total, c = networked_run(path, tmpd / f"bag{i}", args.steps, args.seed, domain)
            run = load_run(tmpd / f"bag{i}")
            if run.comm_steps.tolist() != sim.comm_steps.tolist():
                raise SystemExit(f"run {i}: the networked transmissions differ from the offline run")
            totals.append(total)
            walls.append(c["wall_time_s"])
            tx.append(c["transmissions"])
            rtts.append(c["round_trip_ms"])
        lossy = []  # (wall of the run, transmissions, resends, timeouts, whole run)
        for i in range(0 if args.viz_only else args.runs):
            total, c = networked_run(path, tmpd / f"lossy{i}", args.steps, args.seed, domain, drop=args.drop)
            if load_run(tmpd / f"lossy{i}").comm_steps.tolist() != sim.comm_steps.tolist():
                raise SystemExit(f"lossy run {i}: the networked transmissions differ from the offline run")
            lossy.append((c["wall_time_s"], c["transmissions"], c["resends"], c["timeouts"], total))
        key = tmpd / "key"
        key.write_bytes(b"a shared secret for the benchmark, 32 bytes or more\n")
        keyed = []  # (wall of the run, round trip median, whole run)
        for i in range(0 if args.viz_only else args.runs):
            total, c = networked_run(path, tmpd / f"keyed{i}", args.steps, args.seed, domain, key_file=key)
            if load_run(tmpd / f"keyed{i}", key=key.read_bytes().strip()).comm_steps.tolist() != \
                    sim.comm_steps.tolist():
                raise SystemExit(f"keyed run {i}: the networked transmissions differ from the offline run")
            keyed.append((c["wall_time_s"], c["round_trip_ms"]["median"], total))
        n_rtt = sum(r["n"] for r in rtts)
        med = [r["median"] for r in rtts]
        p99 = [r["p99"] for r in rtts]

    print(f"networked system, phi1, {args.steps} steps, seed {args.seed}, {args.runs} runs, "
          f"{tx[0]} transmissions per run (offline: {sim.transmissions}), {os.cpu_count()} CPUs")
    print(f"{'measure':<52} {'median':>10} {'min':>9} {'max':>9}  target")
    print(f"{'lockstep run, plant k = 0 .. last step, viz on [s]':<52} {np.median(walls):>10.3f} {min(walls):>9.3f} "
          f"{max(walls):>9.3f}  < 15 s")
    print(f"{'whole run incl. start-up, discovery, exit [s]':<52} {np.median(totals):>10.3f} {min(totals):>9.3f} "
          f"{max(totals):>9.3f}")
    print(f"{'state -> packet round trip, median per run [ms]':<52} {np.median(med):>10.3f} {min(med):>9.3f} "
          f"{max(med):>9.3f}  median < 2 ms")
    print(f"{'state -> packet round trip, p99 per run [ms]':<52} {np.median(p99):>10.3f} {min(p99):>9.3f} "
          f"{max(p99):>9.3f}")
    print(f"{'visualisation off, plant k = 0 .. last step [s]':<52} {np.median(off_walls):>10.3f} "
          f"{min(off_walls):>9.3f} {max(off_walls):>9.3f}")
    print(f"{'visualisation off, whole run incl. start-up [s]':<52} {np.median(off_totals):>10.3f} "
          f"{min(off_totals):>9.3f} {max(off_totals):>9.3f}")
    slower = np.median(walls) / np.median(off_walls) - 1
    print(f"{'visualisation on vs off, lockstep run (medians)':<52} {slower:>+10.1%} {'':>9} {'':>9}  <= +20 %")
    if args.viz_only:
        print(f"{'offline simulate, same run (no network) [s]':<52} {t_sim:>10.3f}")
        return 0
    lw = [r[0] for r in lossy]
    print(f"{f'lossy link ({args.drop:.0%} each way), plant k = 0 .. last [s]':<52} {np.median(lw):>10.3f} "
          f"{min(lw):>9.3f} {max(lw):>9.3f}")
    print(f"{'lossy link, whole run incl. start-up [s]':<52} {np.median([r[4] for r in lossy]):>10.3f} "
          f"{min(r[4] for r in lossy):>9.3f} {max(r[4] for r in lossy):>9.3f}")
    print(f"{'lossy link, transmissions / resends / timeouts':<52} "
          + "   ".join(f"{r[1]}/{r[2]}/{r[3]}" for r in lossy) + "  (per run; same transmissions as offline)")
    kw = [r[0] for r in keyed]
    print(f"{'authenticated (HMAC-SHA256), plant k = 0 .. last [s]':<52} {np.median(kw):>10.3f} {min(kw):>9.3f} "
          f"{max(kw):>9.3f}")
    km = [r[1] for r in keyed]
    print(f"{'authenticated, round trip median per run [ms]':<52} {np.median(km):>10.3f} {min(km):>9.3f} "
          f"{max(km):>9.3f}")
    print(f"{'authenticated, whole run incl. start-up [s]':<52} {np.median([r[2] for r in keyed]):>10.3f} "
          f"{min(r[2] for r in keyed):>9.3f} {max(r[2] for r in keyed):>9.3f}")
    print(f"{'offline simulate, same run (no network) [s]':<52} {t_sim:>10.3f}")
    print(f"({n_rtt} round trips in all)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
