# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Low-level planning (paper Section V.B): the tube schedule, the self-triggered controller, task switches."""

from .schedule import CONTAINMENT_TOL, TRIGGER_TOL, Schedule, build_schedule, plan_pairs
from .packet import Packet
from .self_triggered import SelfTriggeredController
from .switching import Segment, SwitchingController, SwitchRecord

__all__ = [
    "CONTAINMENT_TOL", "TRIGGER_TOL", "Packet", "Schedule", "Segment", "SelfTriggeredController", "SwitchRecord",
    "SwitchingController", "build_schedule", "plan_pairs",
]
