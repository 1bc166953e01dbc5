"""docs/results.md's view of what each world allows: the clairvoyant bound and difficulty.

Every row carries its world's facts (:mod:`bench.world_facts`): whether the clairvoyant
planner finds a way, its arrival, BARN's metrics. From them: success over the solvable
worlds and arrival over the clairvoyant arrival, per sweep (:func:`bound_table`); the
held-out check that the clairvoyant planner is never beaten (:func:`held_out`); success
against difficulty, one line per planner, per suite (:func:`difficulty_figure`); the
ranked suites by bin (:func:`ranked_table`); the Ray timings (:func:`ray_table`).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from bench.ladder import RUNGS  # noqa: E402
from bench.ranked import BINS, FAMILIES, ranked_bin  # noqa: E402
from planners.registry import PLANNERS, is_oracle  # noqa: E402

Row = dict[str, Any]
#: The held-out check's tolerance: the clairvoyant arrival at most this much later.
LATE = 0.01
#: The clearance (m) a planner must keep for the bound to hold against it.
BOUND_CLEARANCE = 0.05
#: The x axes of the success-against-difficulty figures: (field, label, harder when larger).
AXES = {
    "closest_obstacle": ("closest obstacle along the optimal path (m)", False),
    "tortuosity": ("tortuosity of the optimal path", True),
    "characteristic_dimension": ("characteristic dimension (m)", False),
    "clairvoyant_slack": ("clairvoyant slack (s)", True),
    "crossing_density": ("movers' crossings per metre of path", True),
    "pedestrians": ("pedestrians", True),
}
#: The axes a suite's figure shows: static worlds, worlds with movers, crowds.
STATIC_AXES = ("closest_obstacle", "tortuosity", "characteristic_dimension")
MOVING_AXES = ("closest_obstacle", "clairvoyant_slack", "crossing_density")
CROWD_AXES = ("pedestrians", "closest_obstacle")
#: Bins per axis of a figure (quantiles of the suite's worlds).
FIGURE_BINS = 4


def _order(values: Iterable[str], known: Iterable[str]) -> list[str]:
    rank = {k: i for i, k in enumerate(known)}
    return sorted(set(values), key=lambda v: (rank.get(v, len(rank)), v))


def _label(planner: str) -> str:
    return f"{planner} (oracle)" if planner in PLANNERS and is_oracle(planner) else planner


def _md(head: list[str], body: list[list[Any]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
            *("| " + " | ".join(str(c) for c in line) + " |" for line in body)]


def _who(row: Row) -> str:
    """The planner's label, or the ablation variant's."""
    return row["variant"] or row["planner"]


def _whos(rows: list[Row]) -> list[str]:
    return _order((_who(r) for r in rows), PLANNERS)


def bound_cell(rows: list[Row]) -> str:
    """A suite's cell: goals over the solvable episodes, and arrival over the clairvoyant.

    Args:
        rows: one planner's episodes on one suite.

    Returns:
        ``"goals/solvable episodes, mean time ratio"``; ``"no bound"`` where the worlds
        have pedestrians (``solvable`` null).
    """
    judged = [r for r in rows if r.get("solvable") is not None]
    if not judged:
        return "no bound"
    ok = [r for r in judged if r["solvable"]]
    goals = sum(r["outcome"] == "goal" for r in ok)
    ratios = [r["time_ratio"] for r in ok if r.get("time_ratio") is not None]
    ratio = f"{np.mean(ratios):.3f}" if ratios else "n/a"
    return f"{goals}/{len(ok)}, {ratio}"


def bound_table(rows: list[Row]) -> list[str]:
    """A sweep's episodes against the clairvoyant bound, planner x rung (x perception).

    Args:
        rows: one sweep's rows.

    Returns:
        Markdown lines: per suite, the worlds the clairvoyant planner solves of those
        swept, then each planner's goals over the solvable episodes and mean arrival
        over the clairvoyant arrival (goals).
    """
    suites = _order((r["suite"] for r in rows), ())
    known = ("paper-static", "paper-dynamic", "static", "cluttered", "dynamic", "stress",
             "crowd", "ablation", *FAMILIES)
    suites = _order(suites, known)
    perceptions = _order((r["perception"] for r in rows), ("static", "all", "none"))
    head = ["planner", "rung", *(["perception"] if len(perceptions) > 1 else [])]
    for s in suites:
        worlds = {(r["index"]): r.get("solvable") for r in rows if r["suite"] == s}
        judged = [v for v in worlds.values() if v is not None]
        head.append(f"{s} ({sum(judged)}/{len(worlds)} solvable)" if judged
                    else f"{s} (no bound)")
    body = []
    for who in _whos(rows):
        for rung in _order((r["rung"] for r in rows), RUNGS):
            for p in perceptions:
                mine = [r for r in rows if _who(r) == who and r["rung"] == rung
                        and r["perception"] == p]
                if not mine:
                    continue
                body.append([_label(who), rung, *([p] if len(perceptions) > 1 else []),
                             *(bound_cell([r for r in mine if r["suite"] == s])
                               for s in suites)])
    return _md(head, body)


def held_out(rows: list[Row]) -> dict[str, Any]:
    """The check that no planner beats the clairvoyant planner (worlds with a bound).

    On every world with a bound (no pedestrians) where some episode reached the goal:
    the clairvoyant planner found a way too, and arrives no more than :data:`LATE` later
    than the episode (``clairvoyant_time <= (1 + LATE) sim_time``). An episode that came
    closer than :data:`BOUND_CLEARANCE` to an obstacle kept less than the clearance the
    bound is for: it is counted apart, not as a counterexample.

    Args:
        rows: every row.

    Returns:
        ``worlds`` (worlds with a goal), ``goals`` (episodes), ``no_way`` (goal episodes
        on worlds the clairvoyant planner calls unsolvable), ``beaten`` (goal episodes
        more than 1 % earlier that kept the clearance), ``closer`` (more than 1 % earlier,
        closer than the clearance), ``worst`` (the least ``time_ratio`` of those keeping
        the clearance) and ``examples`` (up to 10 of the rows of ``no_way`` and
        ``beaten``).
    """
    goals = [r for r in rows if r["outcome"] == "goal" and r.get("solvable") is not None]
    no_way = [r for r in goals if not r["solvable"]]
    early = [r for r in goals if r["solvable"]
             and r["clairvoyant_time"] > (1.0 + LATE) * r["sim_time"]]
    keep = [r for r in early if (r.get("min_clearance") or 0.0) >= BOUND_CLEARANCE]
    kept = [r["time_ratio"] for r in goals if r.get("time_ratio") is not None
            and (r.get("min_clearance") or 0.0) >= BOUND_CLEARANCE]
    return {"worlds": len({(r["suite"], r["index"]) for r in goals}), "goals": len(goals),
            "no_way": len(no_way), "beaten": len(keep), "closer": len(early) - len(keep),
            "worst": min(kept) if kept else None, "examples": (no_way + keep)[:10]}


def held_out_lines(rows: list[Row]) -> list[str]:
    """The held-out check in words and, where it fails, the episodes that fail it.

    Args:
        rows: every row.

    Returns:
        Markdown lines.
    """
    h = held_out(rows)
    dynamic = held_out([r for r in rows if r.get("clairvoyant_slack") is not None])
    lines = [f"On the {h['worlds']} worlds with a bound where some episode reached the goal "
             f"({h['goals']} goals; {dynamic['worlds']} of the worlds have movers, "
             f"{dynamic['goals']} goals there): the clairvoyant planner found no way on "
             f"{h['no_way']}; it was more than 1 % later than an episode that kept the "
             f"5 cm clearance on {h['beaten']} (and than one that came closer than the "
             f"clearance on {h['closer']}); the earliest episode keeping the clearance "
             f"arrived at {h['worst']:.4f} of the clairvoyant time." if h["worst"] else
             "No episode reached the goal on a world with a bound."]
    if h["examples"]:
        lines += ["", *_md(["sweep", "world", "planner", "rung", "time (s)",
                            "clairvoyant (s)", "min clearance (m)"],
                           [[r["sweep"], r["scenario"], _label(r["planner"]), r["rung"],
                             f"{r['sim_time']:.2f}",
                             "no way" if not r["solvable"] else f"{r['clairvoyant_time']:.2f}",
                             f"{r['min_clearance']:.3f}"] for r in h["examples"]])]
    return lines


def stress_lines(rows: list[Row]) -> list[str]:
    """The stress suite against its bound: solvable worlds, success over them, per rung.

    Args:
        rows: the stress sweep's rows.

    Returns:
        Markdown lines.
    """
    worlds = {r["index"]: r.get("solvable") for r in rows}
    solvable = sum(bool(v) for v in worlds.values())
    body = []
    for who in _whos(rows):
        for rung in _order((r["rung"] for r in rows), RUNGS):
            mine = [r for r in rows if _who(r) == who and r["rung"] == rung]
            ok = [r for r in mine if r.get("solvable")]
            goals = sum(r["outcome"] == "goal" for r in ok)
            missed = [r for r in ok if r["outcome"] != "goal"]
            causes = {o: sum(r["outcome"] == o for r in missed)
                      for o in ("collision", "timeout", "stuck", "crash")}
            ratios = [r["time_ratio"] for r in ok if r.get("time_ratio") is not None]
            body.append([_label(who), rung, f"{goals}/{len(ok)}",
                         f"{goals / max(len(ok), 1):.3f}",
                         ", ".join(f"{n} {o}" for o, n in causes.items() if n) or "none",
                         f"{np.mean(ratios):.3f}" if ratios else "n/a",
                         f"{np.median(ratios):.3f}" if ratios else "n/a"])
    return [f"The clairvoyant planner finds a way in {solvable} of the {len(worlds)} worlds "
            f"({len(worlds) - solvable} have none at r_MR + 5 cm before the time limit).",
            "", *_md(["planner", "rung", "goals / solvable worlds", "success over solvable",
                      "the solvable worlds missed", "time / clairvoyant, mean",
                      "median"], body)]


def ranked_table(rows: list[Row]) -> list[str]:
    """The ranked suites' success per bin, planner x rung.

    Args:
        rows: the ranked sweep's rows.

    Returns:
        Markdown lines: per family and bin, goals / episodes and the mean arrival over
        the clairvoyant arrival (no bound with pedestrians).
    """
    cols = [(f, b) for f in FAMILIES for b in BINS
            if any(r["suite"] == f and ranked_bin(f, r["index"]) == b for r in rows)]
    body = []
    for who in _whos(rows):
        for rung in _order((r["rung"] for r in rows), RUNGS):
            mine = [r for r in rows if _who(r) == who and r["rung"] == rung]
            if not mine:
                continue
            cells = []
            for f, b in cols:
                m = [r for r in mine if r["suite"] == f and ranked_bin(f, r["index"]) == b]
                ratios = [r["time_ratio"] for r in m if r.get("time_ratio") is not None]
                cells.append(f"{sum(r['outcome'] == 'goal' for r in m)}/{len(m)}"
                             + (f", {np.mean(ratios):.2f}" if ratios else ""))
            body.append([_label(who), rung, *cells])
    return _md(["planner", "rung", *(f"{f.removeprefix('ranked-')} {b}" for f, b in cols)],
               body)


def _axes_of(rows: list[Row]) -> tuple[str, ...]:
    if any(r.get("pedestrians") for r in rows):
        return CROWD_AXES
    if any(r.get("clairvoyant_slack") is not None for r in rows):
        return MOVING_AXES
    return STATIC_AXES


def difficulty_curve(rows: list[Row], field: str, bins: int = FIGURE_BINS
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Success against one difficulty metric: the worlds in quantile bins of it.

    Args:
        rows: one planner's (and rung's) episodes on worlds with that metric.
        field: the metric (a world fact).
        bins: the number of bins (fewer where the values have fewer distinct levels).

    Returns:
        ``(x, rate, n)``: each bin's median metric, success rate (goals over episodes
        on solvable worlds, or over all where there is no bound) and episodes.
    """
    rows = [r for r in rows if r.get(field) is not None and r.get("solvable") is not False]
    if not rows:
        return np.zeros(0), np.zeros(0), np.zeros(0, dtype=int)
    values = np.array([float(r[field]) for r in rows])
    edges = np.unique(np.quantile(values, np.linspace(0.0, 1.0, bins + 1)))
    which = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, max(len(edges) - 2, 0))
    goal = np.array([r["outcome"] == "goal" for r in rows])
    x, rate, n = [], [], []
    for k in np.unique(which):
        sel = which == k
        x.append(float(np.median(values[sel])))
        rate.append(float(goal[sel].mean()))
        n.append(int(sel.sum()))
    return np.array(x), np.array(rate), np.array(n)


def difficulty_figure(rows: list[Row], title: str, path: Path) -> Path | None:
    """Success against difficulty on one suite: a panel per metric, a line per planner.

    Solid lines are the ideal rung, dashed the realistic one (the other rungs are left
    out); each point is a quantile bin of the suite's worlds.

    Args:
        rows: the suite's rows (one sweep).
        title: the figure's title.
        path: the PNG to write.

    Returns:
        The path, or None without rows (or none with the metrics).
    """
    if not rows:
        return None
    axes_fields = _axes_of(rows)
    fig, axes = plt.subplots(1, len(axes_fields), figsize=(max(4.2 * len(axes_fields), 12.6),
                                                           3.6), dpi=110, squeeze=False)
    whos = _whos(rows)
    for ax, field in zip(axes[0], axes_fields, strict=True):
        label, harder_larger = AXES[field]
        for j, who in enumerate(whos):
            for rung, style in (("ideal", "-"), ("realistic", "--")):
                mine = [r for r in rows if _who(r) == who and r["rung"] == rung]
                x, rate, _ = difficulty_curve(mine, field)
                if len(x):
                    ax.plot(x, 100.0 * rate, style, marker="o", ms=3, color=f"C{j}",
                            label=f"{_label(who)}, {rung}" if field == axes_fields[0] else None)
        ax.set_xlabel(label + ("" if harder_larger else ", harder to the left"))
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
    if not fig.axes[0].get_legend_handles_labels()[0]:  # no world with these metrics
        plt.close(fig)
        return None
    bounded = any(r.get("solvable") is not None for r in rows)
    axes[0][0].set_ylabel("success (%), solvable worlds" if bounded else "success (%)")
    fig.suptitle(title, fontsize=10)
    fig.legend(fontsize=7, loc="lower center", ncol=min(len(whos) * 2, 6),
               bbox_to_anchor=(0.5, -0.02))
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path)
    plt.close(fig)
    return path


def ray_table(timing: dict[str, Any]) -> list[str]:
    """The Ray timings of ``scripts/bench_ray.py``: one sweep on each backend.

    Args:
        timing: ``logs/bench/ray_timing.json``.

    Returns:
        Markdown lines.
    """
    body = [[c["backend"], c["workers"], f"{c['seconds']:.1f}",
             f"{c['episodes_per_second']:.2f}", f"{c['ratio']:.2f}"]
            for c in timing["configurations"]]
    machine = timing.get("machine", {})
    what = (timing.get("tasks") or {}).get("description", "")
    return [f"`scripts/bench_ray.py`: {timing['episodes']} episodes ({what}), "
            f"on {machine.get('cpu', '?')} ({machine.get('cores', '?')} cores), "
            f"{timing.get('date', '?')}; each sweep timed whole, Ray's start-up included; "
            "the rows of every backend " + ("equal the process backend's but for the "
                                            "timings" if timing.get("rows_equal")
                                            else "DIFFER from the process backend's")
            + ".", "",
            *_md(["backend", "workers", "wall time (s)", "episodes / s",
                  "/ process backend"], body)]
