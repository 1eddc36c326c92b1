# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The linters a ROS 2 package runs under ``colcon test``: ament_flake8 and ament_pep257.

Both run through their ament front ends, as ``ament_python`` packages do, on the
package, the launch file, the benchmarks, the tests and ``setup.py``:

- **flake8** with the project's ``[flake8]`` section of ``setup.cfg``: ament's
  own ignore list, a line length of 120, and ``l`` allowed as a name (the
  paper's ``l*``);
- **pep257** with the NumPy convention (the docstrings are numpydoc), missing
  docstrings left to review as ament does (D100-D107), and descriptive
  summaries allowed (D401: "The plan of least cost ...").

ament_copyright is not among the ament linters published as wheels (only
ament_flake8 and ament_pep257 are); in its place a plain check that every
source file carries the SPDX header of ``LICENSE`` (Apache-2.0, as
``package.xml`` says).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATHS = [str(ROOT / p) for p in ("ncs_ltl", "launch", "benchmarks", "test", "setup.py")]
PEP257_IGNORE = ["D100", "D101", "D102", "D103", "D104", "D105", "D106", "D107", "D401"]


@pytest.mark.linter
def test_flake8():
    from ament_flake8.main import main_with_errors

    rc, errors = main_with_errors(argv=["--config", str(ROOT / "setup.cfg"), *PATHS])
    assert rc == 0, f"flake8: {len(errors)} findings\n" + "\n".join(errors)


@pytest.mark.linter
def test_pep257(capsys):
    from ament_pep257.main import main

    rc = main(argv=["--convention", "numpy", "--add-ignore", *PEP257_IGNORE, "--", *PATHS])
    captured = capsys.readouterr()
    findings = [line for line in (captured.out + captured.err).splitlines() if ": D" in line]
    assert rc == 0, f"pep257: {len(findings)} findings\n" + "\n".join(findings)


@pytest.mark.linter
def test_every_source_file_carries_the_licence_header():
    """What ament_copyright would check, which has no wheel: the SPDX identifier of LICENSE in every source file."""
    import subprocess

    files = subprocess.run(["git", "ls-files", "*.py", "scripts/ros/*"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    if not files:  # not a git checkout (an sdist): the files as they are
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*.py") if ".venv" not in p.parts]
    licence = (ROOT / "LICENSE").read_text()
    assert "Apache License" in licence and "Version 2.0" in licence
    missing = [f for f in files if "SPDX-License-Identifier: Apache-2.0" not in (ROOT / f).read_text()[:400]]
    assert not missing, f"{len(missing)} files without the licence header: {missing[:10]}"
