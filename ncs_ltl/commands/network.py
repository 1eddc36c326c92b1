# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl network``: the networked run (recorder, controller, plant as three processes), then where its files are.

A thin shell around :func:`ncs_ltl.ros.network.run_network`; the nodes need
rclpy and the ROS message packages, this command itself does not.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("abstraction", help="abstraction file written by 'ncs-ltl abstract'")
    parser.add_argument("--formula", default="phi1", help="LTL formula (Spot syntax) or phi1/phi2/phi3")
    parser.add_argument("--bag", default="out/run_bag", help="bag folder to record (default: out/run_bag)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing bag folder")
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--disturbance", default="uniform")
    parser.add_argument("--time-scale", type=float, default=0.0, help="0 = lockstep; 1 = real time")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS domain id (default: a free one)")
    parser.add_argument("--logdir", default=None, help="folder of the node logs (default: <bag>_logs)")
    parser.add_argument("--drop", type=float, default=0.0,
                        help="fault injection: fraction of states and of packets lost on the link (seeded)")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds for the whole run")
    parser.add_argument("--namespace", default="", help="run the three nodes under /NAMESPACE (topics, clock)")
    parser.add_argument("--key-file", default=None,
                        help="shared key file: the nodes authenticate every message (HMAC-SHA256)")


def run(args: argparse.Namespace) -> int:
    from ..abstraction.system import load_abstraction
    from ..ros.network import run_network

    load_abstraction(args.abstraction)  # the gate, in one line here, before any node starts
    extra = {}
    if args.drop:
        extra = {"plant": {"drop_packets": args.drop, "drop_seed": args.seed, "packet_timeout": 0.1},
                 "controller": {"drop_states": args.drop, "drop_seed": args.seed + 1}}
    net = run_network(Path(args.abstraction), args.formula, bag=args.bag, steps=args.steps, seed=args.seed,
                      disturbance=args.disturbance, time_scale=args.time_scale, domain_id=args.domain_id,
                      logdir=args.logdir, overwrite=args.overwrite, extra_params=extra, timeout=args.timeout,
                      namespace=args.namespace, key_file=args.key_file)
    print(f"bag            {net.bag}")
    print(f"logs           {net.logdir} ({', '.join(p.name for p in net.logs.values())})")
    print(f"ROS domain     {net.domain_id}, {net.wall_time_s:.2f} s, exit codes "
          + ", ".join(f"{n} {c}" for n, c in net.exit_codes.items()))
    print(f"next           ncs-ltl report {net.bag}" + (f" --key-file {args.key_file}" if args.key_file else ""))
    return 0
