"""Low-level planning (paper Section V.B): the tube schedule and the self-triggered controller."""

from .schedule import CONTAINMENT_TOL, TRIGGER_TOL, Schedule, build_schedule, plan_pairs
from .packet import Packet
from .self_triggered import SelfTriggeredController

__all__ = [
    "CONTAINMENT_TOL", "TRIGGER_TOL", "Packet", "Schedule", "SelfTriggeredController", "build_schedule",
    "plan_pairs",
]
