# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Shared pytest fixtures: the paper's example scenario and its abstraction.

The abstraction of the example is built once per test session (it takes well
under a second) and saved once, so that every test module can use it:

- ``paper_scenario``: the validated :class:`~ncs_ltl.config.Scenario` of
  ``config/paper_example.yaml``;
- ``paper_abstraction``: its :class:`~ncs_ltl.abstraction.system.Abstraction`;
- ``paper_abstraction_path``: the same abstraction saved to a session-temporary
  JSON file (treat it as read-only; copy it before corrupting it).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PAPER_EXAMPLE = REPO / "config" / "paper_example.yaml"


@pytest.fixture(scope="session")
def paper_example_path() -> Path:
    """Path of ``config/paper_example.yaml``."""
    return PAPER_EXAMPLE


@pytest.fixture(scope="session")
def paper_scenario():
    """The validated example scenario (paper Section VI on the project's workspace)."""
    from ncs_ltl.config import load_scenario

    return load_scenario(PAPER_EXAMPLE)


@pytest.fixture(scope="session")
def paper_abstraction(paper_scenario):
    """The example's abstraction, built once per session."""
    from ncs_ltl.abstraction.build import build_abstraction

    return build_abstraction(paper_scenario)


@pytest.fixture(scope="session")
def paper_abstraction_path(paper_abstraction, tmp_path_factory) -> Path:
    """The example's abstraction saved to a session-temporary file (read-only by convention)."""
    from ncs_ltl.abstraction.system import save_abstraction

    path = tmp_path_factory.mktemp("abstraction") / "paper_example.abstraction.json"
    return save_abstraction(paper_abstraction, path)


@pytest.fixture(scope="module", autouse=True)
def _no_planner_left():
    """Stop the planner zygotes a module started, so that no child process outlives it.

    A build stops its own; calling ``analyse_pair`` directly leaves one running until stopped.
    """
    yield
    from ncs_ltl.abstraction.planner import close_all

    close_all()


def live_children() -> list[int]:
    """Live (not zombie) child processes of this test process, read from ``/proc``."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == os.getpid() and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


#: The longest test files (about 50 to 120 s each here), started first: with the files spread over workers
#: (scripts/test.sh: pytest-xdist, --dist loadfile) a long file picked last would run alone at the end.
#: (test_kill9.py is marked ``alone``: scripts/test.sh runs it after the others.)
SLOW_FIRST = ("test_dependencies.py", "test_hostile.py", "test_demo.py", "test_switch_network.py",
              "test_hostile_network.py", "test_integration.py", "test_campaign.py")


def pytest_collection_modifyitems(session, config, items):
    """Run the long files first (the order of the others, and within each file, is kept)."""
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
