# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The ``ncs-ltl`` command: one sub-command per stage of the pipeline.

Each sub-command lives in ``ncs_ltl/commands/<name>.py`` with two functions,
``add_arguments(parser)`` and ``run(args) -> int``. Errors of this package are
printed as one line (``ncs-ltl: error: ...``) with exit status 2, never as a
traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from .errors import NcsLtlError

#: sub-command -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "abstract": ("ncs_ltl.commands.abstract", "build the transition system (tubes) of a scenario"),
    "certify": ("ncs_ltl.commands.certify", "re-check a saved abstraction from the file alone"),
    "plan": ("ncs_ltl.commands.plan", "plan an LTL formula over a saved abstraction"),
    "simulate": ("ncs_ltl.commands.simulate", "closed-loop self-triggered simulation"),
    "network": ("ncs_ltl.commands.network", "run plant, controller and recorder as processes over ROS 2"),
    "campaign": ("ncs_ltl.commands.campaign", "many checked runs (seeds x formulas x disturbances) on every core"),
    "sweep": ("ncs_ltl.commands.sweep", "the front of transmissions against steps per task over nominal speeds"),
    "report": ("ncs_ltl.commands.report", "transmissions and guarantee check of a recorded bag"),
    "demo": ("ncs_ltl.commands.demo", "the main job: the whole pipeline on the built-in example"),
}


def build_parser(available: dict[str, object]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ncs-ltl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, module in available.items():
        p = sub.add_parser(name, help=COMMANDS[name][1], description=COMMANDS[name][1])
        module.add_arguments(p)  # type: ignore[attr-defined]
        p.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    available = {name: importlib.import_module(modname) for name, (modname, _) in COMMANDS.items()}
    parser = build_parser(available)
    args = parser.parse_args(argv)
    try:
        return int(args._module.run(args) or 0)
    except NcsLtlError as exc:
        print(f"ncs-ltl: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ncs-ltl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
