"""Figures as in the paper's Section VI, with matplotlib (Agg, no pyplot state).

- :func:`plot_workspace`: free space with obstacles (black) and regions of interest;
- :func:`plot_tubes`: the tubes ``X_0 .. X_L`` of chosen pairs around their nominal trajectory;
- :func:`plot_trajectory`: a state trajectory with its communication instants as red stars;
- :func:`run_figure`: the four panels for one run (free space, tubes of the plan's
  pairs, trajectory for ``k in [0, 40]`` and for the whole run), written to a file;
- :func:`front_figure`: transmissions against steps per task over a sweep of
  nominal speeds (``ncs-ltl sweep``).

Plots show the first two state coordinates (a projection when ``n > 2``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

from .config import Scenario
from .errors import NcsLtlError

if TYPE_CHECKING:  # matplotlib is imported only when a figure is drawn
    from matplotlib.axes import Axes

    from .abstraction.system import Abstraction
    from .simulation import SimResult

REGION_COLORS = ("#4daf4a", "#377eb8", "#ff7f00", "#984ea3", "#e41a1c", "#a65628", "#f781bf", "#999999")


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


def plot_workspace(ax: "Axes", scenario: Scenario, *, labels: bool = True) -> None:
    """Free space: the outer set, obstacles filled black, regions of interest coloured and named."""
    from matplotlib.patches import Polygon

    ax.add_patch(Polygon(_polygon(scenario.outer.vertices), closed=True, facecolor="white", edgecolor="black",
                         linewidth=1.2, zorder=0))
    for o in scenario.obstacles:
        ax.add_patch(Polygon(_polygon(o.polytope.vertices), closed=True, facecolor="black", edgecolor="black",
                             zorder=1))
    for i, r in enumerate(scenario.regions):
        poly = _polygon(r.polytope.vertices)
        ax.add_patch(Polygon(poly, closed=True, facecolor=REGION_COLORS[i % len(REGION_COLORS)], alpha=0.45,
                             edgecolor="black", linewidth=0.8, zorder=2))
        if labels:
            c = poly.mean(axis=0)
            ax.text(c[0], c[1], f"$\\mathcal{{R}}_{{{r.name[1:]}}}$" if r.name[1:].isdigit() else r.name,
                    ha="center", va="center", fontsize=9, zorder=6)
    V = _polygon(scenario.outer.vertices)
    pad = 0.02 * (V.max(axis=0) - V.min(axis=0))
    ax.set_xlim(V[:, 0].min() - pad[0], V[:, 0].max() + pad[0])
    ax.set_ylim(V[:, 1].min() - pad[1], V[:, 1].max() + pad[1])
    ax.set_aspect("equal")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")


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


def run_figure(scenario: Scenario, abstraction: "Abstraction", result: "SimResult", path: str | Path, *,
               title: str | None = None, first_steps: int = 40, dpi: int = 130) -> Path:
    """Write the four panels of one run to ``path`` (PNG, PDF or SVG by extension).

    Panels: (a) free space; (b) the tubes of the plan's pairs; (c) the
    trajectory for ``k in [0, first_steps]`` with its transmissions; (d) the
    whole run.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .control.schedule import plan_pairs

    plans = [(sg.prefix, sg.cycle) for sg in result.segments] or [(result.prefix, result.cycle)]  # task switches
    pairs = list(dict.fromkeys(p for pr, cy in plans for p in sum(plan_pairs(pr, cy), []) if p[0] != p[1]))
    fig = Figure(figsize=(10, 9.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    (a, b), (c, d) = axes
    plot_workspace(a, scenario)
    a.set_title("(a) free space $\\mathcal{X}$", fontsize=10)
    plot_workspace(b, scenario)
    plot_tubes(b, abstraction, pairs, every=3)
    b.set_title("(b) tubes of the plan's pairs", fontsize=10)
    for ax, k_max, tag in ((c, first_steps, "c"), (d, result.steps, "d")):
        plot_workspace(ax, scenario)
        plot_trajectory(ax, result.states, result.comm_steps, k_max)
        ax.set_title(f"({tag}) $k \\in [0, {k_max}]$: {result.transmissions_until(k_max)} transmissions",
                     fontsize=10)
    if title:
        fig.suptitle(title, fontsize=11)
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
