"""``ncs-ltl certify FILE``: re-check a saved abstraction from the file alone.

Prints one line per check and the verdict; exit status 0 when every check
passes, 1 when one fails (2, with one line, when the file cannot be read).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("abstraction", type=Path, help="abstraction file written by 'ncs-ltl abstract'")
    parser.add_argument("--failures-only", action="store_true", help="print only the failed checks and the verdict")


def run(args: argparse.Namespace) -> int:
    from ..abstraction.certificate import certify
    from ..errors import AbstractionError

    if not args.abstraction.is_file():
        raise AbstractionError(f"{args.abstraction}: no such abstraction file")
    report = certify(args.abstraction)
    text = report.format().splitlines()
    if args.failures_only:
        text = [line for line in text[:-1] if line.startswith("FAIL")] + text[-1:]
    print("\n".join(text))
    return 0 if report.ok else 1
