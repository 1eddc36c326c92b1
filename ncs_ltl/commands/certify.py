# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""``ncs-ltl certify FILE``: re-check a saved abstraction from the file alone.

Prints one line per check and the verdict; exit status 0 when every check
passes, 1 when one fails (2, with one line, when the file cannot be read or is
not a well-formed abstraction file: :func:`ncs_ltl.abstraction.validate.check_document`).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("abstraction", type=Path, help="abstraction file written by 'ncs-ltl abstract'")
    parser.add_argument("--failures-only", action="store_true", help="print only the failed checks and the verdict")


def run(args: argparse.Namespace) -> int:
    from .. import safeio
    from ..abstraction.certificate import certify_dict
    from ..abstraction.validate import check_document
    from ..errors import AbstractionError

    doc = safeio.load_json(args.abstraction, limit=safeio.MAX_ABSTRACTION_BYTES, error=AbstractionError,
                           what="abstraction file")
    try:
        check_document(doc)  # a file that is not a well-formed abstraction is refused, not "certified"
    except AbstractionError as exc:
        raise AbstractionError(f"{args.abstraction}: {exc}") from None
    report = certify_dict(doc, str(args.abstraction))
    text = report.format().splitlines()
    if args.failures_only:
        text = [line for line in text[:-1] if line.startswith("FAIL")] + text[-1:]
    print("\n".join(text))
    return 0 if report.ok else 1
