# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""ncs_ltl: energy-aware networked control under LTL specifications.

Implements Hashimoto, Adachi and Dimarogonas, "Energy-aware networked control
systems under temporal logic specifications": a tube-based abstraction of a
disturbed LTI plant, LTL planning over it, and a self-triggered controller.
The core (everything outside ``ncs_ltl.ros``) does not import ROS.
"""

__version__ = "0.1.0"
