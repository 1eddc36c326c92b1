# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Figures as in the paper's Section VI, with matplotlib (Agg, no pyplot state).

- :func:`plot_workspace`: free space with obstacles (black) and regions of interest;
- :func:`plot_tubes`: the tubes ``X_0 .. X_L`` of chosen pairs around their nominal trajectory;
- :func:`plot_trajectory`: a state trajectory with its communication instants as red stars;
- :func:`run_figure`: one run: four workspace panels (free space, tubes of the plan's
  pairs, trajectory for ``k in [0, 40]`` and for the whole run), then, under them,
  ``l*`` over time with the transmissions, the margin to the current tube's
  boundary, and the cumulative transmissions against the lower bound and
  against periodic sending; drawn by :func:`draw_run_figure` from plain
  :class:`RunFigureData`, which comes from a simulated run (:func:`run_figure_data`)
  or from the markers and the path recorded in a bag
  (:func:`ncs_ltl.ros.viz.bag_figure_data`);
- :func:`front_figure`: transmissions against steps per task over a sweep of
  nominal speeds (``ncs-ltl sweep``);
- :func:`histogram_figure`: histograms side by side (``ncs-ltl campaign``:
  transmissions per lap under each disturbance model).

Plots show the first two coordinates of the scene's projection (:mod:`ncs_ltl.scene`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

from .config import Scenario
from .errors import NcsLtlError
from .scene import REGION_COLORS, RunSeries, Scene, Shape, workspace_scene

if TYPE_CHECKING:  # matplotlib is imported only when a figure is drawn
    from matplotlib.axes import Axes

    from .abstraction.system import Abstraction
    from .simulation import SimResult


def _polygon(vertices: ArrayLike) -> np.ndarray:
    """The 2-D outline (counter-clockwise) of the projection of a polytope's vertices."""
    V = np.asarray(vertices, dtype=float)
    V2 = V[:, :2] if V.shape[1] >= 2 else np.hstack([V, np.zeros((V.shape[0], 1))])
    try:
        hull = ConvexHull(V2)
    except QhullError:
        return V2
    return V2[hull.vertices]


def _save(fig: Any, path: str | Path, dpi: int) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(out, dpi=dpi)
    except (OSError, ValueError) as exc:
        raise NcsLtlError(f"{out}: cannot write the figure ({exc})") from None
    return out


def _outline(shape: Shape) -> np.ndarray:
    P = shape.points
    return _polygon(P if P.shape[1] >= 2 else np.hstack([P, np.zeros_like(P)]))


def plot_workspace(ax: "Axes", scenario: "Scenario | Scene", *, labels: bool = True) -> None:
    """Free space: the outer set, obstacles filled black, regions of interest coloured and named.

    ``scenario`` is a :class:`~ncs_ltl.config.Scenario` or a :class:`~ncs_ltl.scene.Scene`
    (e.g. one read back from a bag's markers).
    """
    from matplotlib.patches import Polygon

    scene = scenario if isinstance(scenario, Scene) else workspace_scene(scenario)
    if scene.outer is not None:
        ax.add_patch(Polygon(_outline(scene.outer), closed=True, facecolor="white", edgecolor="black",
                             linewidth=1.2, zorder=0))
    for o in scene.obstacles:
        ax.add_patch(Polygon(_outline(o), closed=True, facecolor="black", edgecolor="black", zorder=1))
    for i, r in enumerate(scene.regions):
        poly = _outline(r)
        ax.add_patch(Polygon(poly, closed=True, facecolor=REGION_COLORS[i % len(REGION_COLORS)], alpha=0.45,
                             edgecolor="black", linewidth=0.8, zorder=2))
        if labels:
            c = poly.mean(axis=0)
            ax.text(c[0], c[1], f"$\\mathcal{{R}}_{{{r.name[1:]}}}$" if r.name[1:].isdigit() else r.name,
                    ha="center", va="center", fontsize=9, zorder=6)
    lo, hi = scene.bounds()
    lo, hi = (lo[:2], hi[:2]) if lo.size >= 2 else (np.array([lo[0], -1.0]), np.array([hi[0], 1.0]))
    pad = 0.02 * (hi - lo)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])
    ax.set_aspect("equal")
    names = scene.axis_names
    ax.set_xlabel(f"${names[0][0]}_{{{names[0][1:]}}}$")
    ax.set_ylabel(f"${names[1][0]}_{{{names[1][1:]}}}$" if len(names) > 1 else "")


def draw_scene_tubes(ax: "Axes", scene: Scene, *, color: str = "tab:blue") -> None:
    """Outline the scene's (decimated) plan tubes and draw its nominal trajectories as small black marks."""
    from matplotlib.patches import Polygon

    for t in scene.tubes:
        ax.add_patch(Polygon(_outline(t), closed=True, fill=False, edgecolor=color, linewidth=0.5, alpha=0.7,
                             zorder=3))
    for nom in scene.nominals:
        P = nom.points if nom.points.shape[1] >= 2 else np.hstack([nom.points, np.zeros_like(nom.points)])
        ax.plot(P[:, 0], P[:, 1], ".", color="black", markersize=1.5, zorder=4)


def plot_tubes(ax: "Axes", abstraction: "Abstraction", pairs: Sequence[tuple[str, str]], *, every: int = 1,
               color: str = "tab:blue") -> None:
    """Outline the tubes ``X_l = xhat_l + eps_l Z`` of each pair (all start samples), every ``every``-th one.

    The nominal states ``xhat_l`` are drawn as small black marks.
    """
    from matplotlib.patches import Polygon

    Zv = np.asarray(abstraction.Z_vertices, dtype=float)
    for pair in pairs:
        t = abstraction.transitions.get(tuple(pair))
        if t is None or not t.exists:
            raise NcsLtlError(f"plot: the abstraction has no transition {pair[0]} -> {pair[1]}")
        for s in t.samples:
            idx = sorted(set(range(0, t.L + 1, max(1, every))) | {t.L})
            for l in idx:
                ax.add_patch(Polygon(_polygon(s.centers[l] + s.eps[l] * Zv), closed=True, fill=False,
                                     edgecolor=color, linewidth=0.5, alpha=0.7, zorder=3))
            ax.plot(s.centers[:, 0], s.centers[:, 1], ".", color="black", markersize=1.5, zorder=4)


def plot_trajectory(ax: "Axes", states: ArrayLike, comm_steps: ArrayLike | None = None, k_max: int | None = None,
                    *, color: str = "tab:blue") -> None:
    """The trajectory ``x_0 .. x_{k_max}`` (blue) and the communication instants in that range (red stars)."""
    X = np.asarray(states, dtype=float)
    last = X.shape[0] - 1 if k_max is None else min(int(k_max), X.shape[0] - 1)
    ax.plot(X[: last + 1, 0], X[: last + 1, 1], "-", color=color, linewidth=0.9, zorder=5)
    if comm_steps is not None:
        ks = np.asarray(comm_steps, dtype=int)
        ks = ks[ks <= last]
        ax.plot(X[ks, 0], X[ks, 1], "*", color="red", markersize=7, markeredgewidth=0.4,
                markeredgecolor="darkred", zorder=7, label=f"transmissions ({ks.size})")
        ax.legend(loc="lower right", fontsize=7)


@dataclass(frozen=True, eq=False)
class RunFigureData:
    """Everything :func:`draw_run_figure` draws, as plain data.

    Attributes
    ----------
    scene : Scene
        The workspace and the plan's tubes (drawn on its first two coordinates).
    path : ndarray, shape (N + 1, d)
        The true trajectory, one point per step, projected as the scene.
    transmissions : ndarray of int, shape (T,), and tx_points : ndarray, shape (T, d)
        Each transmission's step and point.
    series : RunSeries or None
        The time series (l*, margin, cumulative transmissions, lower bound).
    title, note : str
        The figure's title; a note printed under it (e.g. that the bag had no scene).
    """

    scene: Scene
    path: np.ndarray
    transmissions: np.ndarray
    tx_points: np.ndarray
    series: RunSeries | None
    title: str = ""
    note: str = ""


def run_figure_data(scenario: Scenario, abstraction: "Abstraction", result: "SimResult", *,
                    title: str = "") -> RunFigureData:
    """The :class:`RunFigureData` of a simulated run (the scene and the series from the run's plan and tubes)."""
    from .control import SelfTriggeredController
    from .scene import build_scene, project, run_series

    X = np.asarray(result.states, dtype=float)
    ks = np.asarray(result.comm_steps, dtype=int)
    l_star = result.l_star if len(result.l_star) == len(ks) else None
    segments = list(result.segments)
    if len(segments) <= 1:
        scene = build_scene(scenario, abstraction, result.prefix, result.cycle)
        ctrl = SelfTriggeredController(abstraction, result.prefix, result.cycle, result.horizon, scenario=scenario)
        series = run_series(ctrl, X, ks, l_star)
    else:  # task switches: every segment's tubes, and each segment's series on its own plan, stitched
        scenes = [build_scene(scenario, abstraction, sg.prefix, sg.cycle) for sg in segments]
        tubes = {(t.name, t.sample, t.step): t for sc in scenes for t in sc.tubes}
        nominals = {(nm.name, nm.sample): nm for sc in scenes for nm in sc.nominals}
        scene = dataclasses.replace(scenes[0], tubes=tuple(tubes.values()), nominals=tuple(nominals.values()),
                                    plan_text=" | ".join(sc.plan_text for sc in scenes),
                                    tube_steps={k: v for sc in scenes for k, v in sc.tube_steps.items()})
        series = _switched_series(scenario, abstraction, result, segments, X, ks, l_star)
    return RunFigureData(scene, project(X, scene.axes), ks, project(X[ks], scene.axes), series, title or "")


def _switched_series(scenario: Scenario, abstraction: "Abstraction", result: "SimResult", segments: list,
                     X: np.ndarray, ks: np.ndarray, l_star: np.ndarray | None):
    """The series of a switched run, each segment judged on its own plan.

    Margins on each segment's own tubes (its plan's step ``k - step``), and the lower bound as the sum of the
    segments' bounds (each segment starts with a transmission).
    """
    from .control import SelfTriggeredController
    from .scene import RunSeries, run_series

    N = X.shape[0] - 1
    margin = np.empty(N + 1)
    bound = np.empty(N + 1, dtype=int)
    done = 0
    for i, sg in enumerate(segments):
        end = segments[i + 1].step if i + 1 < len(segments) else N + 1
        ctrl = SelfTriggeredController(abstraction, sg.prefix, sg.cycle, result.horizon, scenario=scenario,
                                       start=sg.start)
        part = run_series(ctrl, X[sg.step:end + (1 if end <= N else 0)], ks[(ks >= sg.step) & (ks < end)] - sg.step)
        margin[sg.step:end] = part.margin[: end - sg.step]
        bound[sg.step:end] = done + part.lower_bound[: end - sg.step]
        done = int(bound[end - 1]) if end - 1 >= sg.step else done
    sent = np.zeros(N + 1, dtype=int)
    np.add.at(sent, ks[ks <= N], 1)
    ls = np.full(ks.shape[0], -1, dtype=int) if l_star is None else np.asarray(l_star, dtype=int)
    return RunSeries(np.unique(ks), ls if ls.shape[0] == np.unique(ks).shape[0] else
                     np.full(np.unique(ks).shape[0], -1, dtype=int), margin, np.cumsum(sent), bound)


def run_figure(scenario: Scenario, abstraction: "Abstraction", result: "SimResult", path: str | Path, *,
               title: str | None = None, first_steps: int = 40, dpi: int = 130) -> Path:
    """Write the figure of one run to ``path`` (PNG, PDF or SVG by extension); see :func:`draw_run_figure`."""
    return draw_run_figure(run_figure_data(scenario, abstraction, result, title=title or ""), path,
                           first_steps=first_steps, dpi=dpi)


def _xy(P: np.ndarray) -> np.ndarray:
    P = np.atleast_2d(np.asarray(P, dtype=float))
    return P[:, :2] if P.shape[1] >= 2 else np.hstack([P, np.zeros_like(P)])


def draw_run_figure(data: RunFigureData, path: str | Path, *, first_steps: int = 40, dpi: int = 130) -> Path:
    """Draw a run: four panels of the space, the tubes and the trajectory, then three over time.

    (a) free space; (b) the plan's tubes; (c) the trajectory for ``k in [0, first_steps]`` with its
    transmissions; (d) the whole run; then, under them, (e) ``l*`` over time with the transmissions,
    (f) the margin of ``x_k`` to the boundary of its tube ``X*_k`` (negative: outside), (g) the
    transmissions over ``[0, k]`` against the lower bound of every horizon-``H`` scheme on these tubes and
    against periodic sending.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = 2 + (3 if data.series is not None else 0)
    fig = Figure(figsize=(10, 9.5 + (6.0 if data.series is not None else 0)))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(rows, 2, height_ratios=[4, 4] + [1.7] * (rows - 2))
    a, b = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    c, d = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    plot_workspace(a, data.scene)
    a.set_title("(a) free space $\\mathcal{X}$", fontsize=10)
    plot_workspace(b, data.scene)
    draw_scene_tubes(b, data.scene)
    b.set_title("(b) tubes of the plan's pairs", fontsize=10)
    X = _xy(data.path)
    N = X.shape[0] - 1
    ks = np.asarray(data.transmissions, dtype=int)
    T = _xy(data.tx_points) if len(ks) else np.zeros((0, 2))
    distinct = lambda k_max: len(set(ks[ks <= k_max].tolist()))  # noqa: E731 (resends share a step)
    for ax, k_max, tag in ((c, min(first_steps, N), "c"), (d, N, "d")):
        plot_workspace(ax, data.scene)
        ax.plot(X[: k_max + 1, 0], X[: k_max + 1, 1], "-", color="tab:blue", linewidth=0.9, zorder=5)
        sel = ks <= k_max
        ax.plot(T[sel, 0], T[sel, 1], "*", color="red", markersize=7, markeredgewidth=0.4, markeredgecolor="darkred",
                zorder=7, label=f"transmissions ({distinct(k_max)})")
        ax.legend(loc="lower right", fontsize=7)
        ax.set_title(f"({tag}) $k \\in [0, {k_max}]$: {distinct(k_max)} transmissions", fontsize=10)
    s = data.series
    if s is not None:
        e, f, g = (fig.add_subplot(grid[2 + i, :]) for i in range(3))
        known = s.l_star >= 0
        e.vlines(s.comm_steps, 0, np.where(known, s.l_star, 0), color="tab:blue", linewidth=0.6, alpha=0.5)
        e.plot(s.comm_steps[known], s.l_star[known], ".", color="tab:blue", markersize=3, label="$l^*$ of each packet")
        e.plot(s.comm_steps, np.zeros_like(s.comm_steps), "|", color="red", markersize=6, label="transmissions")
        e.set_ylabel("$l^*$")
        e.set_title(f"(e) $l^*$ over time with the transmissions ({len(s.comm_steps)})", fontsize=10)
        e.legend(loc="upper right", fontsize=7, ncol=2)
        k = np.arange(s.steps + 1)
        f.plot(k, s.margin, "-", color="tab:green", linewidth=0.7)
        f.axhline(0.0, color="red", linewidth=0.8, linestyle="--")
        f.set_ylabel("margin")
        f.set_title(f"(f) distance of $x_k$ to the boundary of its tube $X^*_k$ (min {s.margin.min():.3g}; "
                    f"< 0: outside)", fontsize=10)
        g.plot(k, s.sent, "-", color="tab:blue", linewidth=1.0, label=f"transmissions ({s.sent[-1]})")
        g.plot(k, s.lower_bound, "--", color="black", linewidth=0.8,
               label=f"lower bound, any horizon-H scheme ({s.lower_bound[-1]})")
        g.plot(k, s.periodic, "-", color="tab:gray", linewidth=0.8, label=f"periodic ({s.periodic[-1]})")
        g.set_xlabel("step $k$")
        g.set_ylabel("sent over $[0, k]$")
        g.set_title("(g) cumulative transmissions", fontsize=10)
        g.legend(loc="lower right", fontsize=7)
        for ax in (e, f, g):
            ax.set_xlim(0, max(1, s.steps))
            ax.grid(True, alpha=0.3)
    if data.title or data.note:
        fig.suptitle(data.title + (f"\n{data.note}" if data.note else ""), fontsize=11)
    fig.tight_layout()
    return _save(fig, path, dpi)


def paper_figure(scenario: Scenario, abstraction: "Abstraction", results: dict[str, "SimResult"],
                 path: str | Path, *,
                 tube_pairs: Sequence[tuple[str, str]] = (("R2", "R3"), ("R3", "R4"), ("R4", "R1")),
                 first_steps: int = 40, dpi: int = 130) -> Path:
    """The paper's Figs. 3-4 on this workspace: free space, three pairs' tubes, and one panel per run.

    ``results`` maps a label (``"phi1"``) to its run; the first one also gets a
    ``k in [0, first_steps]`` panel.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pairs = [p for p in tube_pairs if p in abstraction.transitions and abstraction.transitions[p].exists]
    panels: list[tuple[str, Any]] = [("free space $\\mathcal{X}$", None)]
    panels += [(f"tubes {i} $\\to$ {j}", (i, j)) for i, j in pairs]
    names = list(results)
    if names:
        panels.append((f"{names[0]}, $k \\in [0, {first_steps}]$", (names[0], first_steps)))
    panels += [(f"{n}, $k \\in [0, {results[n].steps}]$", (n, results[n].steps)) for n in names]
    cols = 4 if len(panels) > 4 else len(panels)
    rows = int(np.ceil(len(panels) / cols))
    fig = Figure(figsize=(4 * cols, 4 * rows))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax, (label, what) in zip(axes, panels):
        plot_workspace(ax, scenario, labels=True)
        if isinstance(what, tuple) and isinstance(what[1], str):
            plot_tubes(ax, abstraction, [what], every=2)
            ax.set_title(label, fontsize=10)
        elif isinstance(what, tuple):
            r = results[what[0]]
            plot_trajectory(ax, r.states, r.comm_steps, what[1])
            ax.set_title(f"{label}: {r.transmissions_until(what[1])} tx", fontsize=10)
        else:
            ax.set_title(label, fontsize=10)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    fig.tight_layout()
    return _save(fig, path, dpi)


def front_figure(points: Sequence[Any], path: str | Path, *, title: str | None = None, dpi: int = 130) -> Path:
    """Energy against time per task for a sweep of nominal speeds (``ncs-ltl sweep``), one series per strategy.

    ``points`` are :class:`ncs_ltl.commands.sweep.FrontPoint`: ``x`` steps per lap (or until the stay),
    ``y`` transmissions per lap (or until the stay), ``y_spread`` their min/median/max over laps and
    seeds (drawn as a bar), ``speed`` the nominal speed (0 = automatic), ``on_front`` filled markers.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    styles = {"interpolation": ("tab:blue", "o", "paper's packets (interpolation)"),
              "optimized": ("tab:red", "s", "optimised packets")}
    kind = next((p.kind for p in points if p.kind), "laps")
    for strategy, (color, marker, label) in styles.items():
        pts = sorted((p for p in points if p.strategy == strategy and p.x is not None and p.y is not None),
                     key=lambda p: p.speed)
        if not pts:
            continue
        xs = np.array([p.x for p in pts])
        ys = np.array([p.y for p in pts])
        ax.plot(xs, ys, "-", color=color, linewidth=0.8, alpha=0.6)
        for p in pts:
            if p.y_spread is not None:
                ax.plot([p.x, p.x], [p.y_spread[0], p.y_spread[2]], "-", color=color, linewidth=2, alpha=0.4)
            ax.plot([p.x], [p.y], marker, color=color, markersize=7, markerfacecolor=color if p.on_front else "white")
            ax.annotate("auto" if p.speed == 0 else f"{p.speed:g}", (p.x, p.y), textcoords="offset points",
                        xytext=(5, 5), fontsize=8, color=color)
        ax.plot([], [], marker, color=color, label=label)
    ax.set_xlabel("steps per lap" if kind == "laps" else "steps until the stay begins")
    ax.set_ylabel("transmissions per lap" if kind == "laps" else "transmissions until the stay begins")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, title="filled: on the front; labels: nominal speed", title_fontsize=7)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi)


def histogram_figure(panels: Sequence[tuple[str, str, dict[str, Sequence[float]]]], path: str | Path, *,
                     title: str | None = None, dpi: int = 130) -> Path:
    """Histograms side by side, one panel per ``(title, x label, {series label: values})``, one outline per series.

    Integer bins (the values are counts of transmissions, or rates drawn at
    their own resolution); used by ``ncs-ltl campaign`` for transmissions per
    lap (or sends per 100 steps in a final stay), one series per disturbance model.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cols = max(1, min(3, len(panels)))
    rows = max(1, -(-len(panels) // cols))
    fig = Figure(figsize=(5.2 * cols, 3.8 * rows))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, (name, xlabel, series) in zip(axes, panels):
        values = [np.asarray(v, dtype=float) for v in series.values() if len(v)]
        if values:
            lo = np.floor(min(v.min() for v in values))
            hi = np.ceil(max(v.max() for v in values))
            bins = np.arange(lo - 0.5, hi + 1.5, max(1.0, np.ceil((hi - lo + 1) / 120)))
            for label, v in series.items():
                if len(v):
                    ax.hist(np.asarray(v, dtype=float), bins=bins, histtype="step", linewidth=1.4,
                            label=f"{label} ({len(v)})")
            ax.legend(fontsize=7)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("count")
        ax.grid(True, alpha=0.3)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path, dpi)
