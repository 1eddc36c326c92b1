# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The controller node: answers each valid state of its plant with one input packet (Algorithm 1).

A thin shell around :class:`ncs_ltl.control.SwitchingController` (Algorithm 1
over a plan that a task switch may replace while the robot runs): it loads
the saved abstraction (refusing one built for another scenario), takes the plan
from a plan file or plans the ``formula`` parameter, and pairs with one plant:

- it waits for a plant that announces ``waiting`` (or ``resumed``) for a run
  ``R`` with the same abstraction (SHA-256), scenario and authentication (and,
  with ``run_id`` set, that run only), then announces ``ready`` for ``R`` with its
  instance ``C``, formula, plan, horizon, strategy and the number of packet
  subscribers it has matched (the plant waits for that). If the plant names
  another controller in its ``start``, this one stands by for another plant;
- it answers only states bound to ``R`` (see :mod:`ncs_ltl.ros.messages`) that
  :func:`~ncs_ltl.ros.messages.check_state` accepts, with
  ``controller.packet(k, x)`` bound to ``(R, C)`` on ``ncs/packet``. States of
  other runs, unbound ones and (with ``key_file``) those without a valid tag are
  refused and counted per source; rejected states of the run are logged with
  the reason and counted. Neither is ever answered;
- when the plant announces the end of the run (``done`` or ``failed``) it
  announces ``done`` with its counters, waits (bounded by ``done_timeout``) until a
  recorder of the run has closed its bag (so that every packet it sent is in
  the bag), and exits;
- a plant gone silent (no state, no announcement, no heartbeat of ``R`` for
  ``plant_timeout`` s) ends it with one line and exit status 4; so does waiting
  more than ``match_timeout`` s for a plant at all.

The controller is stateless in what it answers (a packet is a pure function of
``(k, x_k)``), so a controller restarted mid-run with ``resume: true`` pairs with
the running plant's run (from its ``start`` announcement), announces ``resume``,
and answers the plant's next resend exactly as the crashed one would have; the
plant re-pairs with it after its packet timed out. A plant that itself
resumed from a bag (``resumed``) is answered from whatever step it sends. A plant
that announces ``late_packet: hold`` (real time) may send a state after the
requested step when a packet came late; only then is such a state accepted.
``drop_states`` is fault injection: a seeded fraction of the states received is
discarded as if lost on the link (the plant's timeout and resend recover).

Task switches (:mod:`ncs_ltl.control.switching`): ``ros2 param set /controller
formula "F p3 & F G p4"`` (or ``plan`` to a plan file) asks for a new plan
while the run goes on. The parameter callback decides at once, at the
controller's next communication step: the new plan starts from the region the
robot is heading to, with the ``cost`` parameter's cost; a formula that does
not parse, names an unknown proposition, is not stutter-invariant, is
unsatisfiable or has no plan from there is refused and ``param set`` fails with
the reason; the old plan goes on untouched. An accepted request is the pending
switch (a later one replaces it), taken over at the first communication step
inside that region. Every request is announced (``switch_request``: the
record, accepted or refused with its reason, decided at which step), every
switch too (``switch``: the step, the old and the new plan), and ``ready``,
``resume`` and ``done`` carry the whole history (``switches``) and the plans
followed (``segments``), so the bag holds them. Requests and packets run on
the node's one executor thread.

A restarted controller (``resume: true``) answers as the one it replaces only
with that one's switch history. It reads it, when it first answers the plant
(the plant re-paired with it, so the old one has let a packet time out), from
the run's bag: ``switch_history`` (the recorder's bag folder, or a JSON list of
switch records), or else the bag the run's recorder announced (``ready``
carries its path; on the same host). Only records announced by controllers the
run's plant paired with count (:func:`ncs_ltl.simulation.switches.recorded_switches`).
Until then it refuses requests.

Run with ``ros2 run ncs_ltl controller --ros-args --params-file config/controller.yaml``,
``ncs-ltl-controller --ros-args ...`` or ``python -m ncs_ltl.ros.controller_node --ros-args ...``.
"""

from __future__ import annotations

import gc
import hashlib
import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import safeio
from ..abstraction.system import load_abstraction
from ..control import SwitchingController
from ..control.optimized import STRATEGIES
from ..errors import ControlError, NcsLtlError, PlanningError
from . import messages as M
from .common import (
    EXIT_INPUT, EXIT_PLANT_LOST, Announcer, NcsNode, NodeParameterError, Param, file_param, finish_when, run_node,
    scenario_for,
)

#: Largest prediction horizon accepted (the reach-set supports are tabulated up to it for every tube).
MAX_HORIZON = 200

PARAMS = (
    Param("abstraction", "out/abstraction.json", "abstraction file written by 'ncs-ltl abstract'", required=True),
    Param("scenario", "", "scenario file to check the abstraction against ('' = the one stored in it)"),
    Param("formula", "G(F p1 & F p2 & F p3 & F p4)", "LTL formula (Spot syntax) to plan for, or phi1/phi2/phi3; "
          "set while the run goes on, a task switch: re-planned from the region the robot is heading to, or refused "
          "with the reason", required=True, dynamic=True),
    Param("plan", "", "plan file (JSON with prefix and cycle, as 'ncs-ltl plan --json' prints); '' = plan the formula; "
          "set while the run goes on, a switch to that plan (it must start in the region the robot is heading to)",
          dynamic=True),
    Param("horizon", 0, "prediction horizon H (0 = the scenario's; 1 = periodic)", minimum=0, maximum=MAX_HORIZON),
    Param("strategy", "interpolation", "packet inputs: 'interpolation' (the paper's Algorithm 1) or 'optimized' "
          "(an LP picks inputs for the longest silence; same trigger test and guarantee)",
          choices=tuple(STRATEGIES)),
    Param("cost", "transmissions", "what a planned formula minimises: 'transmissions' (its cycle's sends per lap, "
          "then the prefix's), 'steps' (the transitions' L), 'hops' (the paper's fewest regions); not used with a "
          "plan file", choices=("transmissions", "steps", "hops")),  # planning.COSTS (that module loads Spot)
    Param("exit_on_done", True, "exit when the plant announces the end of the run", dynamic=True),
    Param("resume", False, "join a run already under way (a controller restarted mid-run), not a waiting plant"),
    Param("switch_history", "", "with resume: the run's task switches so far, from its bag (the recorder's folder "
          "or .mcap) or a JSON list of switch records; '' = the bag the run's recorder announced"),
    Param("run_id", "", "pair only with the plant of this run ('' = the first plant that fits)"),
    Param("key_file", "", "shared key file: authenticate every state, packet and announcement (HMAC-SHA256); "
          "'' = no authentication"),
    Param("plant_timeout", 5.0, "seconds without a state, announcement or heartbeat of the plant before exiting",
          minimum=0.1, maximum=3600, dynamic=True),
    Param("match_timeout", 60.0, "seconds to wait for a plant to pair with before exiting",
          minimum=0.1, maximum=86400, dynamic=True),
    Param("done_timeout", 10.0, "seconds to wait, after the end of the run, for a recorder to close its bag",
          minimum=0, maximum=3600),
    Param("drop_states", 0.0, "fault injection: fraction of received states discarded as if lost",
          minimum=0, maximum=0.99, dynamic=True),
    Param("drop_seed", 0, "seed of the drop_states draws", minimum=0, maximum=2 ** 63 - 1),
    Param("projection", "", "coordinates the scene and the run are drawn on, for n > 2: two or three of x1 .. xn, "
          "as 'x1,x3' ('' = the first two)"),
    Param("visualization", True, "publish the scene (ncs/scene: the workspace, the plan's tubes and nominals)"),
)

SUMMARY = "The controller: answers each state of its plant with an input packet (Algorithm 1)."


def read_plan_file(path: Path, formula: str) -> tuple[tuple[str, ...], tuple[str, ...], str]:
    """Prefix, cycle and formula (the file's, else ``formula``) from a plan file, read but not checked."""
    d = safeio.load_json(path, limit=safeio.MAX_SMALL_FILE_BYTES, what="plan file",
                         error=lambda msg: NodeParameterError(f"parameter 'plan': {msg}"))
    try:
        prefix, cycle = tuple(str(r) for r in d["prefix"]), tuple(str(r) for r in d["cycle"])
        formula = str(d.get("formula") or formula)
    except (AttributeError, KeyError, TypeError):
        raise NodeParameterError(f"parameter 'plan': {path}: not a plan file (JSON with prefix and cycle)") from None
    if not cycle:
        raise NodeParameterError(f"parameter 'plan': {path}: the cycle is empty")
    return prefix, cycle, formula


def load_plan(path: Path, abstraction: Any, formula: str) -> tuple[tuple[str, ...], tuple[str, ...], str]:
    """Prefix, cycle and formula from a plan file; the plan must satisfy its formula (checked with Spot)."""
    from ..planning.ltl import accepts

    prefix, cycle, formula = read_plan_file(path, formula)
    unknown = [r for r in prefix + cycle if r not in abstraction.states]
    if unknown:
        raise NodeParameterError(f"parameter 'plan': {path}: region {unknown[0]!r} is not in the abstraction")
    props = tuple(abstraction.labels[s] for s in abstraction.states)
    word = [abstraction.labels[r] for r in prefix + cycle]
    try:
        ok = accepts(formula, word[:len(prefix)], word[len(prefix):], props)
    except PlanningError as exc:
        raise NodeParameterError(f"parameter 'formula': {exc}") from None
    if not ok:
        raise NodeParameterError(f"parameter 'plan': {path}: the plan does not satisfy {formula!r}")
    return prefix, cycle, formula


def read_switch_history(path: Path) -> tuple[list[Any], str | None]:
    """The switch records in a bag of the run (its own controllers' announcements) or a JSON file, and its run id.

    The run id is None for a JSON file (a list of records, or an object whose ``switches`` is one).
    """
    from ..simulation.switches import recorded_switches

    where = f"parameter 'switch_history': {path}"
    if path.is_dir() or path.suffix == ".mcap":
        from .bag import load_run

        try:
            run = load_run(path)
        except NcsLtlError as exc:
            raise NodeParameterError(f"{where}: {exc}") from None
        records, problems = recorded_switches(run.infos, run.controller_instances)
        if problems:
            raise NodeParameterError(f"{where}: {problems[0]}")
        return records, run.run_id
    d = safeio.load_json(path, limit=safeio.MAX_SMALL_FILE_BYTES, what="switch history",
                         error=lambda msg: NodeParameterError(f"parameter 'switch_history': {msg}"))
    records = d.get("switches") if isinstance(d, dict) else d
    if not isinstance(records, list):
        raise NodeParameterError(f"{where}: expected a list of switch records (or an object with 'switches')")
    return records, None


def resolve_formula(text: str) -> str:
    """The formula text; ``phi1``/``phi2``/``phi3`` name the paper's formulas."""
    from ..simulation import resolve_formula as named_formula

    if not text.strip():
        raise NodeParameterError("parameter 'formula': is empty")
    return named_formula(text)[1]


class ControllerNode(NcsNode):
    """The networked controller (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ``cli_args``).
    """

    KIND = "controller"
    PARAMS = PARAMS

    def setup(self) -> None:
        p = self.params
        path = file_param(p["abstraction"], "abstraction")
        self.abstraction = load_abstraction(path)
        self.abstraction_path = path.resolve()
        self.abstraction_sha256 = hashlib.sha256(path.read_bytes()).hexdigest()
        self.scenario = scenario_for(p["scenario"], self.abstraction.scenario_raw)
        self.abstraction.check_scenario(self.scenario)
        self.key = M.read_key_file(p["key_file"]) if p["key_file"] else None
        horizon = p["horizon"] or self.scenario.horizon
        from ..planning import check_cost, plan

        try:
            cost = check_cost(p["cost"])
        except PlanningError as exc:
            raise NodeParameterError(f"parameter 'cost': {exc}") from None
        if p["plan"]:
            prefix, cycle, formula = load_plan(file_param(p["plan"], "plan"), self.abstraction,
                                               resolve_formula(p["formula"]))
        else:
            formula = resolve_formula(p["formula"])
            try:
                pl = plan(self.abstraction, formula, cost)
            except PlanningError as exc:
                raise NodeParameterError(f"parameter 'formula': {exc}") from None
            prefix, cycle = pl.prefix, pl.cycle
        self.formula, self.prefix, self.cycle, self.horizon = formula, tuple(prefix), tuple(cycle), horizon
        self.strategy = p["strategy"]
        history: list[Any] = []
        self.history_bag: Path | None = None  # where a resumed controller reads the run's switch history
        self.history_run: str | None = None
        if p["switch_history"]:
            if not p["resume"]:
                raise NodeParameterError("parameter 'switch_history': only for a controller that joins a run under "
                                         "way (resume: true)")
            path = file_param(p["switch_history"], "switch_history") if not Path(p["switch_history"]).is_dir() \
                else Path(p["switch_history"])
            history, self.history_run = read_switch_history(path)
            self.history_bag = path if self.history_run is not None else None
        try:
            self.controller = SwitchingController(self.abstraction, prefix, cycle, horizon, formula=formula,
                                                  scenario=self.scenario, strategy=self.strategy, cost=cost,
                                                  history=history if self.history_bag is None else ())
        except ControlError as exc:
            raise NodeParameterError(f"parameter 'switch_history': {exc}") from None
        #: A resumed controller reads the run's switch history from a bag when it first answers the plant.
        self.history_due = bool(p["resume"]) and (self.history_bag is not None or not p["switch_history"])
        self.segment = len(self.controller.segments) - 1  # the segment whose plan answers now
        self.recorder_bags: dict[str, str] = {}  # recorder instance -> the bag it announced (this run's)
        self.history_of: str | None = None  # the run the controller's requests and switches belong to
        self.period_ns = M.step_period_ns(self.scenario.model.period)

        self.run_id: str | None = None  # the plant run this controller is paired with
        self.plant_instances: set[str] = set()  # the plant processes that announced themselves for that run
        self.state_counts: dict[str, int] = {}  # plant instance -> count of its last state accepted (tagged runs)
        self.packet_count = 0
        self.binding: M.Binding | None = None
        self.resume_mode = p["resume"]
        self.any_first = p["resume"]  # accept a first state at any step (a run under way)
        self.last_k: int | None = None
        self.next_comm_step: int | None = None
        self.last_packet: Any = None
        self.plant_holds_late = False  # the plant announced real time with late packets held: see check_state
        self.plant_info: dict[str, Any] = {}
        self.recorders: set[str] = set()
        self.recorder_seen: dict[str, float] = {}  # recorder instance -> when it last announced itself
        self.closed_by: set[str] = set()
        self._drop_rng = np.random.default_rng(p["drop_seed"])
        self.counters: dict[str, Any] = {"states_received": 0, "states_accepted": 0, "resends_answered": 0,
                                         "packets_sent": 0, "outside_tube": 0, "dropped": 0, "held": 0,
                                         "rejected": M.counters_template(), "foreign": M.SourceCounts(),
                                         "foreign_announcements": M.SourceCounts()}

        self.packet_pub = self.create_publisher(M.message_class(M.TYPE_PACKET), M.TOPIC_PACKET,
                                                M.writer_qos(M.TOPIC_PACKET))
        self.create_subscription(M.message_class(M.TYPE_STATE), M.TOPIC_STATE, self.on_state,
                                 M.qos_profile(M.TOPIC_STATE))
        self.create_subscription(M.message_class(M.TYPE_RUN_INFO), M.TOPIC_RUN_INFO, self.on_info,
                                 M.qos_profile(M.TOPIC_RUN_INFO))
        self.announcer = Announcer(self, key=self.key, stamp=self._t_ns)
        self._matched = -1
        self._t_created = time.monotonic()
        self._last_heard = time.monotonic()
        self._unpaired_since = time.monotonic()
        self._finishing = False
        self.confirmed = False  # the plant named this controller in its 'start' or 'paired'
        self._announced_at = 0.0
        self._match_timer = self.steady_timer(0.05, self._announce_matches)
        self._live_timer = self.steady_timer(0.1, self._check_alive)
        self._setup_viz()
        # Every transition's tubes are precomputed (about 100,000 objects on a 16-region system): a full garbage
        # collection over them takes 40 ms, which a re-plan or a packet would pay at random. They live as long as
        # the node, so they leave the collector's generations.
        gc.freeze()
        self.get_logger().info(
            f"instance {self.instance}: plan {' '.join(self.prefix)} ({' '.join(self.cycle)})^w for "
            f"{self.formula!r}, H = {horizon}, abstraction {self.abstraction_path.name} "
            f"({self.abstraction_sha256[:12]})" + (", authenticated" if self.key else "")
            + ("; joining a run under way" if self.resume_mode else "; waiting for a plant"))

    def _t_ns(self) -> int:
        return (self.last_k or 0) * self.period_ns

    # ------------------------------------------------------------ the scene and /diagnostics (issue 11)
    def _setup_viz(self) -> None:
        from ..errors import ScenarioError
        from ..scene import parse_projection
        from . import viz as V

        try:
            self.axes = parse_projection(self.params["projection"], self.scenario.n)
        except ScenarioError as exc:
            raise NodeParameterError(f"parameter {exc}") from None
        self.scene_pub = V.publisher(self, V.TOPIC_SCENE) if self.params["visualization"] else None
        self.diag_pub = V.publisher(self, V.TOPIC_DIAGNOSTICS)
        self._diag_timer = self.steady_timer(1.0, self._publish_diagnostics)
        self.publish_scene(self.prefix, self.cycle, self.formula)

    def publish_scene(self, prefix: Sequence[str], cycle: Sequence[str], formula: str = "") -> None:
        """(Re)publish ``ncs/scene`` for a plan: at start, and after a plan change (a task switch)."""
        if self.scene_pub is None:
            return
        from . import viz as V

        self.scene_pub.publish(V.scene_bytes(self.scenario, self.abstraction, prefix, cycle, self.axes,
                                             formula or self.formula, self._t_ns(), f"ctl_{self.instance}/"))

    def _publish_diagnostics(self, phase: str = "") -> None:
        from . import viz as V

        phase = phase or (f"paired with run {self.run_id}" if self.run_id else "waiting for a plant")
        counters = {"run_id": self.run_id or "", **self._counters()}
        counters.pop("foreign_announcements", None)
        self.diag_pub.publish(V.diagnostics_bytes(self, counters, phase, self._t_ns()))

    # ------------------------------------------------------------ announcements and pairing
    def describe(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id or "", "scenario_digest": self.scenario.digest,
            "abstraction_path": str(self.abstraction_path), "abstraction_sha256": self.abstraction_sha256,
            "formula": self.formula, "plan": {"prefix": list(self.prefix), "cycle": list(self.cycle)},
            "horizon": self.horizon, "strategy": self.strategy, "cost": self.params["cost"],
            "period_ns": self.period_ns, "switches": [r.to_dict() for r in self.controller.history],
            "segments": [sg.to_dict() for sg in self.controller.segments],
            "packet_subscribers": self._matched, "resume": self.resume_mode,
            "authenticated": self.key is not None, "plants": sorted(self.plant_instances),
            "projection": ",".join(f"x{a + 1}" for a in self.axes),
        }

    def _fits(self, values: dict[str, Any]) -> str | None:
        """Why a plant announcement does not fit this controller (None when it does)."""
        if values.get("scenario_digest") != self.scenario.digest:
            return "another scenario"
        sha = values.get("abstraction_sha256")
        if sha and sha != self.abstraction_sha256:
            return "another abstraction"
        if bool(values.get("authenticated")) != (self.key is not None):
            return "authentication differs"
        return None

    def _pair(self, run: str, values: dict[str, Any], event: str) -> None:
        if self.history_of not in (None, run):  # requests and switches were another run's
            self.controller.reset()
            self.segment = 0
        self.history_of = self.run_id = run
        self.plant_instances = {str(values.get("instance", ""))}
        self.binding = M.Binding(run, controller=self.instance)
        self.plant_info = values
        self.plant_holds_late = values.get("late_packet") == "hold"
        self._last_heard = time.monotonic()
        self._matched = self.packet_pub.get_subscription_count()
        self.announcer.announce(event, self.describe())
        self.get_logger().info(f"paired with the plant of run {run} ({event})")

    def _unpair(self, why: str) -> None:
        self.get_logger().info(f"run {self.run_id}: {why}; standing by for another plant")
        self.run_id, self.binding = None, None
        self.confirmed = False
        self.last_k = self.next_comm_step = self.last_packet = None
        self._unpaired_since = time.monotonic()

    def _announce_matches(self) -> None:
        if self.run_id is None or self.done.done() or self._finishing:
            return
        count = self.packet_pub.get_subscription_count()
        # Again every second until the plant names this controller: a peer may discover a new participant's
        # first writer seconds late (its first announcement is then not delivered before the next heartbeat).
        again = not self.confirmed and time.monotonic() - self._announced_at > 1.0
        if count != self._matched or again:
            self._matched = count
            self._announced_at = time.monotonic()
            self.announcer.announce("resume" if self.resume_mode else "ready", self.describe())

    def on_info(self, msg: Any) -> None:
        try:
            node, event, values = M.info_from_msg(msg)
        except M.MessageError:
            self.counters["foreign_announcements"].add(M.UNBOUND)
            return
        if node == "controller":
            return
        run = M.info_run(values)
        if self.key is not None and not M.info_authentic(msg, self.key):
            self.counters["foreign_announcements"].add(f"{node} {values.get('instance', '?')} (bad or missing tag)")
            return
        if node == "recorder":
            if run and run == self.run_id:
                inst = str(values.get("instance", ""))
                self.recorder_seen[inst] = time.monotonic()
                (self.closed_by if event == "closed" else self.recorders).add(inst)
                if event == "ready" and isinstance(values.get("bag"), str):
                    self.recorder_bags[inst] = values["bag"]
            return
        if node != "plant" or self.done.done():
            return
        if self.run_id is None:
            wanted_run = self.params["run_id"] or self.history_run  # a history bag names its run
            if wanted_run and run != wanted_run:
                return
            wanted = ("start", "paired", "resumed") if self.resume_mode else ("waiting", "resumed")
            if event in wanted and run and self._fits(values) is None:
                self._pair(run, values, "resume" if self.resume_mode else "ready")
            return
        if run != self.run_id:
            return
        inst = str(values.get("instance", ""))
        if event in ("waiting", "resumed"):
            self.plant_instances.add(inst)
        elif inst not in self.plant_instances:  # the run's word only from a plant instance of the run
            self.counters["foreign_announcements"].add(f"plant {inst} (not a plant instance of run {run})")
            return
        self._last_heard = time.monotonic()
        if event in ("start", "paired") and values.get("controller") == self.instance:
            self.confirmed = True
        if event == "start":
            chosen = values.get("controller")
            if chosen and chosen != self.instance and not self.resume_mode:
                self._unpair(f"the plant paired with controller {chosen}")
            else:
                self.plant_holds_late = self.plant_holds_late or values.get("late_packet") == "hold"
        elif event == "paired" and values.get("replaces") == self.instance:
            self._unpair(f"the plant re-paired with controller {values.get('controller')}")
        elif event == "resumed":  # the plant was restarted from the bag: answer from whatever step it sends
            self.confirmed = False
            self.last_k = self.next_comm_step = self.last_packet = None
            self.any_first = True
            self.plant_info = values
            self.announcer.announce("resume" if self.resume_mode else "ready", self.describe())
        elif event in ("done", "failed"):
            self._end(values)

    def _end(self, values: dict[str, Any]) -> None:
        if self._finishing:
            return
        self._finishing = True
        k = values.get("counters", {}).get("transmissions")
        self._publish_diagnostics("done")  # before 'done': the recorder closes its bag once it has that
        self.announcer.announce("done", {**self.describe(), "counters": self._counters()})
        self.get_logger().info(f"run {self.run_id} over: {self.counters['packets_sent']} packets sent, "
                               f"{sum(self.counters['rejected'].values())} states rejected, "
                               f"{sum(self.counters['foreign'].values())} foreign states refused"
                               + (f" ({k} transmissions)" if k is not None else ""))
        if self.params["exit_on_done"]:
            finish_when(self, 0, self._confirmed, self.params["done_timeout"],
                        lambda: self.announcer.announce("bye", {"run_id": self.run_id or ""}))

    def _holding(self) -> bool:
        """Whether a controller joining a run under way must still wait before it answers.

        It answers only once its packet writer is matched by the plant and the run's recorders: a packet the
        recorder never heard would be missing from the bag.
        """
        if not self.resume_mode:
            return False
        alive = sum(1 for t in self.recorder_seen.values() if time.monotonic() - t < 3.0)
        recorders = max(alive, 1 if self.plant_info.get("wait_for_recorder", True) else 0)
        return self.packet_pub.get_subscription_count() < 1 + recorders

    def _confirmed(self) -> bool:
        """A live recorder of the run has closed its bag (it holds every packet sent), or no recorder is alive."""
        alive = [i for i, t in self.recorder_seen.items() if time.monotonic() - t < 3.0]
        return bool(self.closed_by) or not alive

    def _counters(self) -> dict[str, Any]:
        return {**self.counters, "foreign": dict(self.counters["foreign"]),
                "foreign_announcements": dict(self.counters["foreign_announcements"])}

    def _check_alive(self) -> None:
        if self.done.done() or self._finishing:
            return
        now = time.monotonic()
        clock = self.clock_note()
        if self.run_id is not None and self.plant_silent(self._last_heard, self.params["plant_timeout"]):
            self.error_line(f"the plant of run {self.run_id} has been silent for {self.params['plant_timeout']:g} s "
                            f"(no state, no announcement, no heartbeat): exiting")
            self.announcer.announce("done", {**self.describe(), "counters": self._counters(),
                                             "reason": "plant silent"})
            finish_when(self, EXIT_PLANT_LOST, None, 0, linger=0.2)
        elif self.run_id is None and now - self._unpaired_since > self.params["match_timeout"]:
            self.error_line(f"no plant to pair with within {self.params['match_timeout']:g} s (is one running on "
                            f"this ROS_DOMAIN_ID and namespace, with the same abstraction?)"
                            + (f"; {clock}" if clock else ""))
            finish_when(self, EXIT_PLANT_LOST, None, 0)

    # ------------------------------------------------------------ states
    def on_state(self, msg: Any) -> None:
        """One state in, at most one packet out (the pure controller behind a check)."""
        if self.params["drop_states"] and self._drop_rng.random() < self.params["drop_states"]:
            self.counters["dropped"] += 1  # fault injection: lost on the link, never seen
            return
        self.counters["states_received"] += 1
        verdict = M.check_state(msg, M.StateExpectation(self.last_k, self.next_comm_step, self.controller.n,
                                                        self.any_first, self.plant_holds_late, self.run_id or "",
                                                        self.key, frozenset(self.plant_instances),
                                                        self.state_counts), self.period_ns)
        if isinstance(verdict, M.Foreign):
            self.counters["foreign"].add(verdict.source)
            self.debug(lambda: f"state refused: {verdict}")
            return
        self._last_heard = time.monotonic()
        if isinstance(verdict, M.Rejection):
            self.counters["rejected"][verdict.reason] += 1
            self.get_logger().warning(f"state rejected: {verdict}")
            return
        if verdict.binding is not None and verdict.binding.tag:
            self.state_counts[verdict.binding.plant] = verdict.binding.count
        if self._holding():
            self.counters["held"] += 1  # the plant will send again after its timeout
            return
        resend = verdict.k == self.last_k  # same answer: a pure function of (k, x_k) and the switch history
        if self.history_due and not resend:
            self.history_due = False
            if not self._restore_history():
                return
        pkt = self.last_packet if resend else self.controller.packet(verdict.k, verdict.x)
        switched = not resend and pkt.segment != self.segment
        if switched:
            self._announce_switch(pkt.segment)  # before the new plan's first packet leaves
        self.last_k = verdict.k
        self.next_comm_step, self.last_packet = pkt.next_comm_step, pkt
        self.counters["states_accepted"] += 1
        self.counters["resends_answered"] += int(resend)
        self.counters["outside_tube"] += int(pkt.status != "ok" and not resend)
        if pkt.status != "ok" and not resend:
            self.get_logger().warning(f"step {verdict.k}: {pkt.reason}")
        assert self.binding is not None
        self.packet_count += 1
        self.packet_pub.publish(M.packet_to_msg(verdict.k, pkt.inputs, self.period_ns, self.binding, self.key,
                                                count=self.packet_count))
        self.counters["packets_sent"] += 1
        self.debug(lambda: f"state k = {verdict.k} answered" + (" again (resend)" if resend else "")
                           + f": l* = {pkt.inputs.shape[0]}, next state at k = {pkt.next_comm_step}")
        if switched:  # the scene markers of the new plan (visualisation)
            seg = self.controller.segments[pkt.segment]
            self.publish_scene(seg.prefix, seg.cycle, seg.formula or "")

    # ------------------------------------------------------------ task switches
    def check_parameter_changes(self, changes: dict[str, Any]) -> None:
        """``formula`` and ``plan`` set at run time: one task-switch request, decided at once (module docstring)."""
        asked = {n: changes[n] for n in ("formula", "plan") if n in changes}
        super().check_parameter_changes({n: v for n, v in changes.items() if n not in asked})
        if asked:
            self._switch_request(asked)

    def _not_taking_requests(self) -> str | None:
        if self._finishing or self.done.done():
            return "the run is over"
        if self.history_due or (self.resume_mode and self.last_k is None):
            return ("this controller joined a run under way: it takes requests once it has answered its plant "
                    "(it reads the run's switch history then); ask again")
        return None

    def _switch_request(self, asked: dict[str, Any]) -> None:
        name = "plan" if "plan" in asked else "formula"
        why_not = self._not_taking_requests()
        if why_not:
            raise NodeParameterError(f"parameter {name!r}: refused: {why_not}")
        text = resolve_formula(asked.get("formula", self.params["formula"]))
        path = asked.get("plan", "" if "formula" in asked else self.params["plan"])
        ctrl = self.controller
        if path:
            try:
                prefix, cycle, text = read_plan_file(file_param(path, "plan"), text)
            except NodeParameterError as exc:
                rec = ctrl.refuse(text, str(exc).removeprefix("parameter 'plan': "))
            else:
                rec = ctrl.request(text, plan=(prefix, cycle))
        else:
            rec = ctrl.request(text)
        status = ctrl.status()
        self.announcer.announce("switch_request", {"run_id": self.run_id or "", "record": rec.to_dict(),
                                                   "status": list(status), "pending": None if ctrl.pending is None
                                                   else ctrl.pending.request})
        if not rec.accepted:
            self.get_logger().info(f"request {rec.request} ({rec.formula!r}) refused at k = {rec.step}: {rec.reason}")
            raise NodeParameterError(f"parameter {name!r}: refused: {rec.reason}")
        gc.freeze()  # the new plan's tables live until the run ends too (see setup)
        self.get_logger().info(f"request {rec.request} ({rec.formula!r}) accepted at k = {rec.step}: plan "
                               f"{rec.word()} from {rec.start}, switched at the first communication step in "
                               f"{rec.start} ({rec.decide_s * 1e3:.1f} ms)")

    def _announce_switch(self, index: int) -> None:
        ctrl = self.controller
        self.segment = index
        info = ctrl.describe_switch(index)
        rec = next(r for r in ctrl.history if r.request == info["request"])
        self.announcer.announce("switch", {"run_id": self.run_id or "", **info, "record": rec.to_dict()},
                                stamp_ns=info["step"] * self.period_ns)
        self.get_logger().info(f"k = {info['step']}: switched to {rec.word()} for {rec.formula!r} (request "
                               f"{rec.request}, decided at k = {rec.step})")

    def _restore_history(self) -> bool:
        """A resumed controller: the run's switch history from its bag, before its first answer (module docstring).

        Returns False when the history contradicts this controller (the node then ends with one line).
        """
        bags = [Path(self.history_bag)] if self.history_bag is not None else \
            [Path(b) for i, b in self.recorder_bags.items()]
        for bag in bags:
            try:
                records, run = read_switch_history(bag)
            except NodeParameterError as exc:
                self.get_logger().warning(f"switch history not read: {exc}")
                continue
            if run != self.run_id:
                self.get_logger().warning(f"switch history: {bag} records run {run}, not {self.run_id}")
                continue
            try:
                self.controller.restore(records)
            except ControlError as exc:
                self.error_line(f"the run's switch history ({bag}) does not fit this controller: {exc}")
                finish_when(self, EXIT_INPUT, None, 0)
                return False
            self.segment = len(self.controller.segments) - 1
            self.get_logger().info(f"switch history of run {self.run_id}: {len(records)} records from {bag}, "
                                   f"segment {self.segment} ({self.controller.segments[-1].word()}) answers")
            return True
        self.get_logger().warning(f"run {self.run_id}: no switch history could be read (no bag of its recorder "
                                  "is readable here): answering as if no task switch had been made")
        return True


def main(args: Sequence[str] | None = None) -> int:
    """``ros2 run ncs_ltl controller`` / ``ncs-ltl-controller``."""
    return run_node(lambda argv: ControllerNode(), args, kind="controller", params=PARAMS, summary=SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
