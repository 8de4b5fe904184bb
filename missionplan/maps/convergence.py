"""The GA's convergence (``convergence.png``, like the paper's Figures 5, 8 and 11), readable at its value.

Two panels on linear axes.  Left, the whole run: best, mean and worst objective per generation,
the axis clipped to the range the population spends the run in (the first generations'
values, often a hundred times larger, are marked as off the scale instead of squashing the
rest).  Right, the best value alone from where it comes within a few percent of its final
value: the final value and the generation from which the best stays within
``CONVERGED_WITHIN`` of it are drawn and written on the plot.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..atomic import write_bytes_atomic  # noqa: E402

CONVERGED_WITHIN = 0.001  # the best is "converged" once it stays within 0.1% of its final value
TAIL_WITHIN = 0.05  # the right panel starts where the best comes within 5% of its final value
CLIP_QUANTILE = 0.99  # the left panel's top: this quantile of the worst value after the first generations


@dataclass(frozen=True)
class ConvergenceFacts:
    """What the plot states, computed from the history alone."""

    generations: int
    final: float  # the best at the end: the plan's objective
    ga_final: float  # the GA's own last best (before the final local search, when there is one)
    converged_at: int  # 1-based generation from which the GA's best <= ga_final * (1 + CONVERGED_WITHIN)
    tail_from: int  # 1-based first generation of the right panel
    clip_top: float  # the left panel's upper limit
    first_best: float
    final_search: bool  # the last value holds the local search after the GA


def convergence_facts(best, worst, final_search: bool = False) -> ConvergenceFacts | None:
    best = np.asarray(best, dtype=float)
    worst = np.asarray(worst, dtype=float)
    if not np.isfinite(best).any():
        return None
    g = len(best)
    final = float(best[np.isfinite(best)][-1])
    final_search = bool(final_search and g >= 2 and np.isfinite(best[-1]) and np.isfinite(best[-2]))
    ga = best[:-1] if final_search else best
    ga_final = float(ga[np.isfinite(ga)][-1])
    outside = np.flatnonzero(~(ga <= ga_final + abs(ga_final) * CONVERGED_WITHIN))
    converged_at = int(outside[-1]) + 2 if len(outside) else 1
    outside = np.flatnonzero(~(best <= final + abs(final) * TAIL_WITHIN))
    tail_from = int(outside[-1]) + 2 if len(outside) else 1
    tail_from = max(1, min(tail_from, converged_at - max(1, g // 50)))
    settle = min(g - 1, max(5, g // 50))  # skip the first 2% (at least 5) generations
    tail = worst[settle:][np.isfinite(worst[settle:])]
    top = float(np.quantile(tail, CLIP_QUANTILE)) if len(tail) else float(np.nanmax(worst))
    top = max(top, float(np.nanmax(best[settle:])) if g > settle else final)
    return ConvergenceFacts(g, final, ga_final, converged_at, tail_from, top, float(best[np.isfinite(best)][0]),
                            final_search)


def _number(value: float) -> str:
    """A figure as a person reads it: 74,180 rather than 7.418e+04; 144.9 rather than 144.94412."""
    if abs(value) >= 1000:
        return f"{value:,.0f}"
    return f"{value:.4g}" if abs(value) >= 1 else f"{value:.3g}"


def _unit_label(unit: str) -> tuple[str, str]:
    """(axis label, unit for numbers) of the objective."""
    if unit == "nmi":
        return "longest path (nmi)", "nmi"
    return f"longest mission time ({unit})", unit


def draw_convergence(history, *, title: str | None = None, dpi: int = 110) -> tuple[Figure, ConvergenceFacts | None]:
    unit = getattr(history, "unit", "nmi")
    label, short = _unit_label(unit)
    best = np.asarray(history.best, dtype=float)
    mean = np.asarray(history.mean, dtype=float)
    worst = np.asarray(history.worst, dtype=float)
    facts = convergence_facts(best, worst, bool(getattr(history, "final_search", False)))
    fig = Figure(figsize=(10.0, 4.2), dpi=dpi)
    FigureCanvasAgg(fig)
    heading = f"{title}: GA convergence" if title else "GA convergence"
    if facts is None:
        fig.text(0.5, 0.5, f"{heading}\nno generations were run", ha="center", va="center", fontsize=11)
        return fig, None
    fig.suptitle(f"{heading}: {label} per generation", fontsize=10.5, x=0.06, ha="left", y=0.97)
    left = fig.add_axes((0.07, 0.13, 0.43, 0.72))
    right = fig.add_axes((0.57, 0.13, 0.41, 0.72))
    gens = np.arange(1, facts.generations + 1)

    left.plot(gens, worst, color="#b0b0b0", linewidth=0.7, label="worst")
    left.plot(gens, mean, color="#1f77b4", linewidth=0.8, label="mean")
    left.plot(gens, best, color="#d62728", linewidth=1.5, label="best")
    lo = min(float(np.nanmin(best)), facts.final)
    span = max(facts.clip_top - lo, abs(facts.final) * 0.01, 1e-9)
    left.set_ylim(lo - 0.05 * span, facts.clip_top + 0.08 * span)
    left.set_xlim(1, max(2, facts.generations))
    peak = float(np.nanmax(worst)) if np.isfinite(worst).any() else facts.clip_top
    if peak > facts.clip_top + 0.08 * span:
        left.annotate(f"off the scale: up to {_number(peak)} {short} in the first generations",
                      xy=(1, facts.clip_top + 0.08 * span), xytext=(0.06, 0.93), textcoords="axes fraction",
                      fontsize=7.5, color="#444444", va="top", bbox=dict(facecolor="white", edgecolor="none",
                                                                         alpha=0.85, pad=1.5),
                      arrowprops=dict(arrowstyle="->", color="#777777", linewidth=0.8))
    left.axhline(facts.final, color="#d62728", linewidth=0.6, linestyle=":")
    left.set_title("whole run (linear axis, clipped)", fontsize=9)
    left.set_xlabel("generation")
    left.set_ylabel(label)
    left.grid(alpha=0.3)
    left.legend(fontsize=8, loc="upper right")

    sel = gens >= facts.tail_from
    ga_sel = sel & (gens < facts.generations) if facts.final_search else sel
    right.step(gens[ga_sel], best[ga_sel], where="post", color="#d62728", linewidth=1.5)
    if facts.final_search:
        right.plot([facts.generations], [facts.final], marker="o", color="#d62728", markersize=6, linestyle="none")
        right.annotate(f"local search after the GA: {facts.ga_final:.6g} → {facts.final:.6g} {short}",
                       xy=(facts.generations, facts.final), xytext=(0.97, 0.12), textcoords="axes fraction",
                       ha="right", fontsize=7.5, arrowprops=dict(arrowstyle="->", color="#777777", linewidth=0.8))
    right.axhline(facts.final, color="#333333", linewidth=0.8, linestyle="--")
    right.axvline(facts.converged_at, color="#333333", linewidth=0.8, linestyle=":")
    b_hi = float(np.nanmax(best[sel])) if sel.any() else facts.final
    pad = max(b_hi - facts.final, abs(facts.final) * 0.002, 1e-9)
    right.set_ylim(facts.final - 0.35 * pad, b_hi + 0.3 * pad)
    right.set_xlim(facts.tail_from, max(facts.tail_from + 1, facts.generations))
    right.text(0.98, 0.95, f"final best {facts.final:.6g} {short}", transform=right.transAxes, ha="right",
               va="top", fontsize=9, fontweight="bold")
    within = f"{100 * CONVERGED_WITHIN:g}%"
    what = "GA's best" if facts.final_search else "best"
    right.text(0.98, 0.86, f"the {what} is within {within} of {facts.ga_final:.6g} {short} from generation "
                           f"{facts.converged_at:,} of {facts.generations:,}",
               transform=right.transAxes, ha="right", va="top", fontsize=7.5)
    right.text(0.98, 0.79, f"generation 1: {_number(facts.first_best)} {short}", transform=right.transAxes,
               ha="right", va="top", fontsize=7.5, color="#555555")
    right.set_title(f"best from generation {facts.tail_from:,} (within {100 * TAIL_WITHIN:g}% of final)",
                    fontsize=9)
    right.set_xlabel("generation")
    right.grid(alpha=0.3)
    return fig, facts


def plot_convergence(history, path: str | Path, *, title: str | None = None) -> None:
    """Writes the convergence figure of a GA history to ``path`` (PNG, atomically)."""
    fig, _ = draw_convergence(history, title=title)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    write_bytes_atomic(path, buf.getvalue())
