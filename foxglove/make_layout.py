# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Write ``foxglove/ncs_ltl.json``, the Foxglove layout of ncs_ltl, with foxglove-sdk's layout types.

Panels: a 3D view of the scene and the run (top-down on the ``map`` frame), a
plot of ``l*`` and of the transmissions over time, a plot of x(t), and the
diagnostics (summary and detail). Topic names are those of a system started in
the root namespace (``/ncs/...``); with ``-r __ns:=/robot1`` they become
``/robot1/ncs/...`` (change them in the panels' settings).

Usage: ``python foxglove/make_layout.py [OUT]`` (default: beside this file).
The test suite checks that the committed JSON is what this script writes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from ncs_ltl.ros import viz as V  # noqa: E402


def topic(relative: str) -> str:
    return relative if relative.startswith("/") else "/" + relative


def layout() -> fl.Layout:
    markers = fl.BaseRendererRosMarkerTopicSettings(visible=True)
    three_d = fl.ThreeDeePanel(title="scene and run (frame map)", config=fl.ThreeDeeConfig(
        follow_tf="map", fixed_frame="map", follow_mode="follow-none",
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=14.0, phi=0.0, theta_offset=0.0,
                                            target_offset=(0.0, 0.0, 0.0)),
        topics={topic(V.TOPIC_SCENE): markers, topic(V.TOPIC_TRAJECTORY): markers,
                topic(V.TOPIC_TRANSMISSIONS): markers, topic(V.TOPIC_TUBE): markers,
                topic(V.TOPIC_PATH): fl.BaseRendererPosesTopicSettings(visible=True)}))
    metrics = topic(V.TOPIC_METRICS)
    l_star = fl.PlotPanel(title="l* and transmissions over time", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{metrics}.position[{V.METRICS.index('l_star')}]", label="l* of each packet",
                             timestamp_method="headerStamp", show_line=False),
               fl.PlotSeries(value=f"{metrics}.position[{V.METRICS.index('transmissions')}]",
                             label="transmissions so far", timestamp_method="headerStamp",
                             line_interpolation="step", use_right_y_axis=True)],
        show_legend=True, x_axis_val="timestamp"))
    position = topic(V.TOPIC_POSITION)
    xt = fl.PlotPanel(title="x(t) (projected)", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{position}.point.x", label="first coordinate", timestamp_method="headerStamp"),
               fl.PlotSeries(value=f"{position}.point.y", label="second coordinate",
                             timestamp_method="headerStamp")],
        show_legend=True, x_axis_val="timestamp"))
    diag = topic(V.TOPIC_DIAGNOSTICS)
    summary = fl.DiagnosticsSummaryPanel(title="diagnostics", config=fl.DiagnosticsSummaryConfig(
        topic_to_render=diag, sort_by_level=True))
    detail = fl.DiagnosticsDetailPanel(title="diagnostics detail", config=fl.DiagnosticsDetailConfig(
        topic_to_render=diag))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=l_star), fl.SplitItem(content=xt), fl.SplitItem(content=summary),
        fl.SplitItem(content=detail)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(content=three_d, proportion=1.4), fl.SplitItem(content=right, proportion=1.0)]))


def layout_json() -> str:
    return json.dumps(json.loads(layout().to_json()), indent=2, sort_keys=True) + "\n"


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE / "ncs_ltl.json"
    out.write_text(layout_json())
    print(out)
