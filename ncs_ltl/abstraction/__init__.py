# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The abstraction of paper Section IV: tubes, reachability and the finite transition system.

- :mod:`.build` -- ``build_abstraction(scenario, progress=None) -> Abstraction``;
- :mod:`.trajectory` -- OMPL routes (in a forked child process) and OSQP nominal trajectories;
- :mod:`.tubes` -- Problem 1 and the communication-aware second stage on HiGHS, (D.1), (D.2), Remark 2;
- :mod:`.invariance` -- self-loops by robust controlled invariance;
- :mod:`.system` -- the saved file (``save_abstraction`` / ``load_abstraction``);
- :mod:`.certificate` -- ``certify(path)``, an independent numpy-only re-check of a saved file.

Nothing is imported here, so that importing the certificate does not pull in the builder.
"""
