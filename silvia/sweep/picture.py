"""The sweep's picture: which contact sequence wins where (PNG, matplotlib's Agg canvas).

Two panels over the same (S_mu, S_tau) axes:

- left, what ``silvia plan`` does at those factors: a plain cell is the recommended (safe) plan;
  a hatched, paler cell has verified plans but none keeps the margin limit in every round (the
  cheapest of them is shown; silvia plan writes nothing there); grey with a cross: infeasible;
- right, the cheapest verified plan at any margin: the paper's criterion (cost alone). A dotted
  cell is a tie: another sequence's verified plan costs less than ``tie`` more (the cost does not
  choose there; the initial guess does).

Where the winner changes along the paper's nominal row (its S_tau) and column (its S_mu), a red
dashed edge marks the change on each panel and a box lists the measured changes beside the
paper's reported points.

The paper's reported points are drawn on both as numbered stars; the legend gives each one's
sequence and factors. The
figure is built on a bare ``Figure`` with the Agg canvas (no pyplot, no global backend state) and
written atomically.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from planner.sweep import COST_TIE, SweepRow, changes_along
from silvia.sweep.reference import PaperPoint
from silvia.yamlio import atomic_write_bytes

__all__ = ["render_map", "sequence_colours"]

_FIXED = {"3-3": "#1f77b4", "4-2": "#ff7f0e", "2-4": "#2ca02c"}  # the paper's three, always the same colours
_OTHERS = ["#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#7f7f7f", "#aec7e8", "#ffbb78",
           "#98df8a", "#ff9896", "#c5b0d5", "#c49c94"]
_INFEASIBLE = "#d9d9d9"


def sequence_colours(names: Sequence[str]) -> dict[str, str]:
    """A colour per sequence name: the paper's three fixed, the others in order of appearance."""
    out = dict(_FIXED)
    k = 0
    for n in names:
        if n and n not in out:
            out[n] = _OTHERS[k % len(_OTHERS)]
            k += 1
    return out


def _edges(values: list[float]) -> list[float]:
    """Cell edges halfway between grid values (a single value gets a ±5 % cell)."""
    if len(values) == 1:
        return [values[0] * 0.95, values[0] * 1.05]
    mids = [(a + b) / 2 for a, b in zip(values, values[1:])]
    return [values[0] - (mids[0] - values[0])] + mids + [values[-1] + (values[-1] - mids[-1])]


def _panel(ax: Axes, rows: list[SweepRow], colours: dict[str, str], which: str, points: list[PaperPoint],
           mus: list[float], taus: list[float], label_cells: bool, tie: float) -> None:
    em, et = _edges(mus), _edges(taus)
    for r in rows:
        i, j = mus.index(r.s_mu), taus.index(r.s_tau)
        x0, x1, y0, y1 = em[i], em[i + 1], et[j], et[j + 1]
        seq = r.sequence if which == "plan" else r.cheapest_sequence
        if not seq:
            face, hatch, alpha, text = _INFEASIBLE, "xx", 1.0, "infeasible"
        elif which == "plan" and not r.safe:
            face, hatch, alpha, text = colours[seq], "///", 0.45, seq
        elif which == "cheapest" and r.runner_up_gap < tie:  # nan (no other sequence) compares False
            face, hatch, alpha, text = colours[seq], "..", 0.6, f"{seq}\ntie"
        else:
            face, hatch, alpha, text = colours[seq], None, 1.0, seq
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=face, alpha=alpha, hatch=hatch,
                               edgecolor="white", linewidth=0.8))
        if label_cells:
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, "×" if text == "infeasible" else text, ha="center",
                    va="center", fontsize=7, color="black")
    xs = em + [p.s_mu for p in points]
    ys = et + [p.s_tau for p in points]
    pad_x, pad_y = 0.03 * (max(xs) - min(xs)), 0.03 * (max(ys) - min(ys))
    ax.set_xlim(min(xs) - pad_x, max(xs) + pad_x)
    ax.set_ylim(min(ys) - pad_y, max(ys) + pad_y)
    for k, p in enumerate(points, start=1):  # numbered stars; the legend says what each is (labels
        ax.plot([p.s_mu], [p.s_tau], marker="*", markersize=15, color="gold", markeredgecolor="black",  # would
                linestyle="none", zorder=5)  # overlap: the paper's points lie close together)
        ax.annotate(str(k), (p.s_mu, p.s_tau), xytext=(7, 5), textcoords="offset points", fontsize=8,
                    fontweight="bold", zorder=6,
                    bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.9, "linewidth": 0.5})
    _thresholds(ax, rows, which, points, em, et, mus, taus)
    ax.set_xlabel("S_mu, friction safety factor (the planner uses mu / S_mu)")
    if which == "plan":
        ax.set_ylabel("S_tau, torque safety factor (the planner uses tau_max / S_tau)")


def _thresholds(ax: Axes, rows: list[SweepRow], which: str, points: list[PaperPoint], em: list[float],
                et: list[float], mus: list[float], taus: list[float]) -> None:
    """Mark where the winner changes along the paper's nominal row and column, and list the changes
    next to the paper's own points (so the measured thresholds read against 1.46 and 0.85)."""
    nominal = next((p for p in points if p.note == "nominal"), points[0] if points else None)
    if nominal is None:
        return
    cheapest = which == "cheapest"
    row_tau = min(taus, key=lambda v: abs(v - nominal.s_tau))
    col_mu = min(mus, key=lambda v: abs(v - nominal.s_mu))
    lines = []
    if len(mus) > 1:
        j = taus.index(row_tau)
        for a, b, before, after in changes_along(rows, s_tau=nominal.s_tau, cheapest=cheapest):
            x = em[mus.index(b)]
            ax.plot([x, x], [et[j], et[j + 1]], color="red", ls="--", lw=2, zorder=4)
            lines.append(f"S_tau {row_tau:g}: {before} -> {after} between S_mu {a:g} and {b:g}")
    if len(taus) > 1:
        i = mus.index(col_mu)
        for a, b, before, after in changes_along(rows, s_mu=nominal.s_mu, cheapest=cheapest):
            y = et[taus.index(b)]
            ax.plot([em[i], em[i + 1]], [y, y], color="red", ls="--", lw=2, zorder=4)
            lines.append(f"S_mu {col_mu:g}: {before} -> {after} between S_tau {a:g} and {b:g}")
    paper = [f"paper: {p.sequence} at S_mu {p.s_mu:g}, S_tau {p.s_tau:g}" for p in points if p is not nominal]
    text = "measured (red dashes):\n" + ("\n".join(lines) if lines else "no change on these lines") + "\n" + "\n".join(paper)
    ax.text(0.99, 0.99, text, transform=ax.transAxes, ha="right", va="top", fontsize=6.5, zorder=7,
            bbox={"boxstyle": "round,pad=0.3", "facecolor": "white", "alpha": 0.85, "linewidth": 0.5})


def render_map(rows: list[SweepRow], path: Path, *, title: str, margin_limit: float,
               points: Sequence[PaperPoint] = (), tie: float = COST_TIE) -> Path:
    """Draw the map of ``rows`` (one per cell of a full grid) and write it to ``path`` as PNG, atomically."""
    mus = sorted({r.s_mu for r in rows})
    taus = sorted({r.s_tau for r in rows})
    colours = sequence_colours([r.sequence for r in rows] + [r.cheapest_sequence for r in rows])
    fig = Figure(figsize=(13.5, 6.2), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    label_cells = max(len(mus), len(taus)) <= 24
    _panel(axes[0], rows, colours, "plan", list(points), mus, taus, label_cells, tie)
    _panel(axes[1], rows, colours, "cheapest", list(points), mus, taus, label_cells, tie)
    axes[0].set_title(f"silvia plan's choice (margin >= {margin_limit:g} in every round)", fontsize=10)
    axes[1].set_title("cheapest verified plan, any margin (the paper's criterion: cost only)", fontsize=10)
    used = sorted({r.sequence for r in rows if r.sequence} | {r.cheapest_sequence for r in rows if r.cheapest_sequence},
                  key=lambda s: (list(_FIXED).index(s) if s in _FIXED else len(_FIXED), s))
    handles: list[object] = [Patch(facecolor=colours[s], label=s) for s in used]
    handles += [Patch(facecolor="#888888", alpha=0.45, hatch="///",
                      label=f"no plan keeps margin {margin_limit:g}: cheapest fragile plan shown, none written"),
                Patch(facecolor=_INFEASIBLE, hatch="xx", label="infeasible: no start converged"),
                Patch(facecolor="#888888", alpha=0.6, hatch="..",
                      label=f"cost-only tie: another sequence within {tie:g} (the initial guess decides)"),
                *[Line2D([], [], marker="*", markersize=12, color="gold", markeredgecolor="black", linestyle="none",
                         label=f"paper {k}: {p.sequence} at S_mu {p.s_mu:g}, S_tau {p.s_tau:g} ({p.note})")
                  for k, p in enumerate(points, start=1)]]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.subplots_adjust(left=0.06, right=0.99, top=0.9, bottom=0.24, wspace=0.05)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return atomic_write_bytes(path, buf.getvalue())
