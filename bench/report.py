"""docs/results.md from the results files: tables, figures, and the README's headline.

Reads what ``make bench`` wrote under ``logs/``: the sweeps' rows
(``logs/bench/results.jsonl``), the ablation's choice measure
(``logs/bench/ablation_choice.json``), the planner timing (``logs/bench_planner.json``),
the closed loop's speed (``logs/bench_loop.json``) and the run's machine, date and
commit (``logs/bench/run.json``). Writes ``docs/results.md``, its figures as PNG
beside it, and the block of README.md between :data:`BEGIN` and :data:`END`. A part
whose input is missing is left out (and said so). Run alone:
``python -m bench.report``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from bench import bound_report as bound  # noqa: E402
from bench.ladder import RUNGS  # noqa: E402
from bench.ranked import FAMILIES  # noqa: E402
from bench.suites import PAPER, ROOT, SCENARIOS, SWEEPS, VARIANTS  # noqa: E402
from bench.sweep import read_rows  # noqa: E402
from planners.registry import PLANNERS, is_oracle  # noqa: E402
from world.scenario import load_scenario  # noqa: E402

BEGIN = "<!-- results:begin (written by make bench: python -m bench.report) -->"
END = "<!-- results:end -->"
#: The paper's Table 4 (MATLAB): PSO-MFB and MFB alone on the static scene.
PAPER_TABLE4 = {"pso-mfb": (14.793, 14.7785, 14.8083, 0.06759, "3.2-3.7 min"),
                "mfb": (14.815, 14.793, 14.8798, 0.06750, "0.55-1.22 min")}
#: The exact shortest path among the static scene's circles inflated by r_MR alone.
R_MR_OPTIMUM = 14.5249
Row = dict[str, Any]


# ---------------------------------------------------------------- machine and run


def machine() -> dict[str, Any]:
    """What made the results: CPU model, cores, versions, date (UTC) and commit.

    Returns:
        ``cpu``, ``cores``, ``python``, ``mujoco``, ``numpy``, ``date``, ``commit``.
    """
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for name in ("mujoco", "numpy"):  # from the installed metadata: nothing is imported
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "?"
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            **versions, "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "commit": commit()}


def commit(root: Path = ROOT) -> str:
    """The checkout's commit, marked when the code differs from it.

    Args:
        root: the repository.

    Returns:
        The short hash (``+ changes`` when files that run are modified), or ``unknown``.
    """
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "psomfb", "perception",
                                "planners", "world", "sim", "bench", "models", "scripts"],
                               cwd=root, check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + (" + uncommitted changes" if dirty.strip() else "")


# ---------------------------------------------------------------- small helpers


def _f(value: Any, digits: int = 4) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def _goals(rows: list[Row]) -> str:
    return f"{sum(r['outcome'] == 'goal' for r in rows)}/{len(rows)}"


def _coll(rows: list[Row]) -> int:
    return sum(r["outcome"] == "collision" for r in rows)


def _label(planner: str) -> str:
    return f"{planner} (oracle)" if planner in PLANNERS and is_oracle(planner) else planner


def _md(head: list[str], body: list[list[Any]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
            *("| " + " | ".join(str(c) for c in line) + " |" for line in body)]


def _order(values: Iterable[str], known: Iterable[str]) -> list[str]:
    rank = {k: i for i, k in enumerate(known)}
    return sorted(set(values), key=lambda v: (rank.get(v, len(rank)), v))


def _select(rows: list[Row], **match: Any) -> list[Row]:
    return [r for r in rows if all(r.get(k) == v for k, v in match.items())]


def _planners(rows: list[Row]) -> list[str]:
    return _order((r["planner"] for r in rows), PLANNERS)


def _rungs(rows: list[Row]) -> list[str]:
    return _order((r["rung"] for r in rows), RUNGS)


def _ratio_cell(rows: list[Row]) -> str:
    return f"{_goals(rows)}, {_f(_mean(r['length_ratio'] for r in rows))}"


def _moving_cell(rows: list[Row]) -> str:
    return f"{_goals(rows)}, {_coll(rows)}"


def _suites(rows: list[Row]) -> list[str]:
    return _order((r["suite"] for r in rows), (*PAPER, "static", "cluttered", "dynamic"))


def _scope(rows: list[Row]) -> str:
    """What a sweep's rows cover: episodes, worlds and seeds per suite, perceptions, rungs."""
    parts = []
    for suite in _order((r["suite"] for r in rows), (*PAPER, "static", "cluttered", "dynamic",
                                                      "stress", "crowd", "ablation")):
        mine = _select(rows, suite=suite)
        worlds = len({r["index"] for r in mine})
        seeds = len({(r["index"], r["seed"]) for r in mine}) // worlds
        parts.append(f"{suite} ({seeds} seed" + "s" * (seeds > 1) + ")" if suite in PAPER
                     else f"{worlds} {suite} worlds x {seeds} seed" + "s" * (seeds > 1))
    return (f"{len(rows)} episodes: " + ", ".join(parts) + "; perception "
            + ", ".join(_order((r["perception"] for r in rows), ("static", "all", "none")))
            + "; rungs " + ", ".join(_rungs(rows)) + ".")


def _moving(suite: str) -> bool:
    return suite in ("paper-dynamic", "dynamic", "stress", "crowd", "ranked-dynamic",
                     "ranked-crowd")


# ---------------------------------------------------------------- the sweeps' tables


def _table_default(rows: list[Row]) -> list[str]:
    """Planner x perception: goals and length / optimum (static) or collisions (moving)."""
    suites = _suites(rows)
    head = ["planner", "perception", *(
        f"{s}: goal, {'collisions' if _moving(s) else 'length / optimum'}" for s in suites)]
    body = []
    for planner in _planners(rows):
        for perception in _order((r["perception"] for r in _select(rows, planner=planner)),
                                 ("static", "all", "none")):
            mine = _select(rows, planner=planner, perception=perception)
            body.append([_label(planner), "truth" if is_oracle(planner) else perception, *(
                (_moving_cell if _moving(s) else _ratio_cell)(_select(mine, suite=s))
                for s in suites)])
    return _md(head, body)


def _table_paper_static(rows: list[Row]) -> list[str]:
    """The paper's Table 7 view of the static scene in MuJoCo, one line per planner."""
    body = []
    for planner in _planners(rows):
        ok = [r for r in _select(rows, planner=planner) if r["outcome"] == "goal"]
        if not ok:
            body.append([_label(planner), f"0/{len(_select(rows, planner=planner))}", *[""] * 5])
            continue
        fit = [r["fitness"] for r in ok]
        ln = [r["length_to_goal"] for r in ok]
        body.append([_label(planner), len(ok), _f(max(fit), 5), _f(min(fit), 5),
                     _f(_mean(fit), 5), _f(min(ln)), _f(_mean(ln))])
    body.append(["paper's PSO-MFB (Table 4)", 10, "0.06766", "0.06752", "0.06759", "14.7785",
                 "14.7929"])
    return _md(["planner", "runs (goal)", "max fitness", "min fitness", "mean fitness",
                   "best length to goal (m)", "mean length to goal (m)"], body)


def _table_global(rows: list[Row]) -> list[str]:
    """Planner x rung on the paper's scenes, cluttered and dynamic worlds."""
    body = []
    for planner in _planners(rows):
        for rung in _rungs(rows):
            mine = _select(rows, planner=planner, rung=rung)
            clut = _select(mine, suite="cluttered")
            ratios = [r["length_ratio"] for r in clut if r["length_ratio"] is not None]
            plan = [1e3 * (_mean(r["planning_time"] for r in _select(mine, suite=s)) or 0.0)
                    for s in ("cluttered", "dynamic")]
            body.append([_label(planner), rung, _ratio_cell(_select(mine, suite="paper-static")),
                         _moving_cell(_select(mine, suite="paper-dynamic")),
                         f"{_goals(clut)}, {_coll(clut)}, {_f(_mean(ratios))}, "
                         f"{_f(max(ratios) if ratios else None)}",
                         _moving_cell(_select(mine, suite="dynamic")),
                         f"{plan[0]:.1f} / {plan[1]:.1f}"])
    n_c = len({r["index"] for r in _select(rows, suite="cluttered")})
    n_d = len({r["index"] for r in _select(rows, suite="dynamic")})
    return _md(["planner", "rung", "paper static: goal, length / optimum",
                   "paper dynamic: goal, collisions",
                   f"cluttered ({n_c}): goal, collisions, length / optimum, max",
                   f"dynamic ({n_d}): goal, collisions",
                   "planning per episode, cluttered / dynamic (ms)"], body)


def _table_paper_dynamic(rows: list[Row]) -> list[str]:
    """Every episode on the paper's dynamic scene: outcome, clearances, length, time."""
    body = [[_label(r["planner"]), r["rung"], r["seed"], r["outcome"], _f(r["min_clearance"], 3),
             _f(r["swept_min_clearance"], 3), _f(r["length_to_goal"], 3), _f(r["sim_time"], 1)]
            for planner in _planners(rows) for rung in _rungs(rows)
            for r in sorted(_select(rows, planner=planner, rung=rung), key=lambda r: r["seed"])]
    return _md(["planner", "rung", "seed", "outcome", "min clearance (m)",
                   "swept min clearance (m)", "length to goal (m)", "time (s)"], body)


def _table_ladder(rows: list[Row]) -> list[str]:
    """Goals and collisions per rung; then clearance and time to goal of the goals."""
    rungs = _rungs(rows)
    goals = [[_label(p), *(f"{_goals(m)} ({_coll(m)} coll.)"
                           for m in (_select(rows, planner=p, rung=g) for g in rungs))]
             for p in _planners(rows)]
    detail = []
    for p in _planners(rows):
        for g in rungs:
            ok = [r for r in _select(rows, planner=p, rung=g) if r["outcome"] == "goal"]
            detail.append([_label(p), g, _f(_mean(r["min_clearance"] for r in ok), 3),
                           _f(_mean(r["sim_time"] for r in ok), 1)])
    return [*_md(["planner", *rungs], goals), "",
            *_md(["planner", "rung", "mean min clearance (m), goals",
                     "mean time to goal (s)"], detail)]


def _table_stress(rows: list[Row]) -> list[str]:
    """Outcomes and the checks of the stress suite, per planner and rung."""
    body = []
    for p in _planners(rows):
        for g in _rungs(rows):
            m = _select(rows, planner=p, rung=g)
            ok = [r for r in m if r["outcome"] != "crash"]
            body.append([_label(p), g, len(m), *(sum(r["outcome"] == o for r in m) for o in (
                "goal", "collision", "stuck", "timeout", "crash")),
                sum(bool(r["undetected"]) for r in ok),
                sum(r["caught_between_steps"] for r in ok),
                sum(r["contact_mismatches"] for r in ok),
                sum(not r["within_limit"] for r in ok),
                sum(bool(r["mujoco_warnings"]) for r in ok)])
    return _md(["planner", "rung", "episodes", "goal", "collision", "stuck", "timeout",
                   "crash", "undetected collisions", "caught only between steps",
                   "contact/rule mismatch steps", "over time limit",
                   "episodes with MuJoCo warnings"], body)


#: CrowdNav's discomfort distance (m): the robot's surface within it of a person's.
DISCOMFORT_DISTANCE = 0.2
#: The outcomes the crowd table gives as rates, in its order.
CROWD_OUTCOMES = ("goal", "collision", "timeout", "stuck", "crash")


def crowd_figures(rows: list[Row]) -> dict[str, Any]:
    """CrowdNav's figures over some episodes.

    As CrowdNav's evaluation counts them (Chen et al. 2019; ``vita-epfl/CrowdNav``,
    ``crowd_nav/utils/explorer.py``, ``run_k_episodes``): the rate of each outcome, the
    navigation time of the successes, and the time in danger (closer than the
    discomfort distance to a person) over the time of all the episodes together.
    CrowdNav's "average min separate distance in danger" is replaced by the closest
    approach to a person, per episode.

    Args:
        rows: the episodes' results rows.

    Returns:
        ``episodes``; ``rates``: outcome -> its share of the episodes, for each of
        :data:`CROWD_OUTCOMES`; ``time``: the mean ``sim_time`` of the goals (CrowdNav's
        navigation time, None without goals); ``discomfort``: the share of the
        simulated time the robot spent within :data:`DISCOMFORT_DISTANCE` of a person,
        over all the episodes together (each episode's ``discomfort_share`` weighted by
        its ``sim_time``, as CrowdNav counts its danger steps over all the steps of
        all its episodes; None without the field); ``closest_mean``, ``closest_min``:
        the mean and the smallest of the episodes' ``pedestrian_min_clearance`` (m,
        surface to surface; None without the field).
    """
    n = len(rows)
    rates = {o: sum(r["outcome"] == o for r in rows) / n if n else 0.0 for o in CROWD_OUTCOMES}
    timed = [(r["discomfort_share"], r["sim_time"]) for r in rows
             if r.get("discomfort_share") is not None and r.get("sim_time") is not None]
    total = sum(t for _, t in timed)
    closest = [r["pedestrian_min_clearance"] for r in rows
               if r.get("pedestrian_min_clearance") is not None]
    return {"episodes": n, "rates": rates,
            "time": _mean(r["sim_time"] for r in rows if r["outcome"] == "goal"),
            "discomfort": sum(d * t for d, t in timed) / total if total > 0 else None,
            "closest_mean": _mean(closest), "closest_min": min(closest) if closest else None}


def _table_crowd(rows: list[Row]) -> list[str]:
    """A table per rung: each planner's CrowdNav figures (:func:`crowd_figures`)."""
    out: list[str] = []
    for rung in _rungs(rows):
        body = []
        for p in _planners(rows):
            f = crowd_figures(_select(rows, planner=p, rung=rung))
            if not f["episodes"]:
                continue
            body.append([_label(p), f["episodes"], *(f"{f['rates'][o]:.2f}" for o in
                                                    CROWD_OUTCOMES),
                         _f(f["time"], 1), _f(f["discomfort"], 3),
                         f"{_f(f['closest_mean'], 3)} / {_f(f['closest_min'], 3)}"])
        out += [f"Rung `{rung}`:", "", *_md(
            ["planner", "episodes", "success", "collision", "timeout", "stuck", "crash",
             "time to goal (s), successes", f"discomfort (time within "
             f"{DISCOMFORT_DISTANCE} m)", "closest approach (m), mean / min"], body), ""]
    return out[:-1]


def _table_ablation(rows: list[Row], choice: dict[str, Any] | None) -> list[str]:
    """Each variant: its evaluations and chosen fitness, its closed-loop lengths."""
    body = []
    for name in _order((r["variant"] for r in rows), VARIANTS):
        mine = _select(rows, variant=name)
        paper = [r for r in _select(mine, suite="paper-static") if r["outcome"] == "goal"]
        rand = [r for r in mine if r["suite"] != "paper-static"]
        ok = [r for r in rand if r["outcome"] == "goal"]
        c = (choice or {}).get(name)
        lengths = [r["length_to_goal"] for r in paper]
        body.append([name, f"{c['evaluations']:.0f}" if c else "n/a",
                     _f(c["fitness_vs_best"]) if c else "n/a",
                     f"{c['states_within_0.1pct']:.0%}" if c else "n/a",
                     _f(_mean(lengths)), _f(min(lengths) if lengths else None),
                     f"{len(ok) / max(len(rand), 1):.0%}",
                     _f(_mean(r["length_to_goal"] for r in ok))])
    return _md(["variant", "evaluations / choice", "chosen fitness / best variant's",
                   "states within 0.1 % of the best", "paper static: mean length to goal (m)",
                   "best", "random static: success", "mean length to goal (m)"], body)


def _table_planner(timing: dict[str, Any]) -> list[str]:
    """The paper's Table 4 view: the kinematic backend's runs beside the paper's."""
    body = []
    for name, p in timing["planners"].items():
        ln = p["lengths"]
        body.append([f"{name}, this testbed", _f(p["length_mean"]), _f(min(ln)), _f(max(ln)),
                     _f(p["fitness_mean"], 5), f"{p['scene_planning_s_mean']:.3f} s",
                     f"{p['median_ms_per_plan']:.2f} / {p['p99_ms_per_plan']:.2f} ms"])
    for name, (mean, best, worst, fit, time) in PAPER_TABLE4.items():
        body.append([f"{name}, paper (MATLAB)", mean, best, worst, f"{fit:.5f}", time, ""])
    body.append(["exact shortest path among the circles inflated by r_MR", R_MR_OPTIMUM,
                 "", "", f"{1 / (R_MR_OPTIMUM + 0.001):.5f}", "", ""])
    return _md(["planner", "mean length to goal (m)", "best", "worst", "mean fitness",
                   "planning per scene", "per plan (median / p99)"], body)


def _table_loop(loop: dict[str, Any]) -> list[str]:
    """The closed loop's cost per physics step beside a bare ``mj_step``."""
    bare = loop["bare_steps_per_second"]
    alone = loop.get("physics_only_steps_per_second")
    body = [["bare `mj_step` (MuJoCo alone)", f"{1e6 / bare:.1f}", "1.0", "", "", "", ""]]
    if alone:
        body.append(["physics + sensing + task, fixed command", f"{1e6 / alone:.1f}",
                     f"{bare / alone:.2f}", "", "", "", ""])
    for label, r in loop["loops"].items():
        if "beside" in label:
            continue
        extra = r.get("recording_overhead")
        body.append([f"`{label}`", f"{r['us_per_step']:.1f}", f"{r['loop_over_bare']:.2f}",
                     f"{r['real_time_factor']:.0f}", f"{r['plan_ms_median']:.2f}",
                     f"{r['plan_ms_p99']:.2f}",
                     f"{extra:.0%} on top" if extra is not None else f"{r['planner_share']:.0%}"])
    lines = _md(["loop", "us per physics step", "/ bare `mj_step`", "real-time factor",
                    "plan median (ms)", "plan p99 (ms)", "planner's share"], body)
    static = loop.get("paper_static_planning_s")
    if static:
        lines += ["", "Planning of a whole episode on the paper's static scene: " + ", ".join(
            f"`{p}` {1e3 * t:.1f} ms" for p, t in static.items()) + "."]
    processes = loop.get("process_seconds")
    if processes:
        bare_s = processes["bare"]
        lines += ["", "Whole processes on the paper's dynamic scene, start-up included "
                  "(wall seconds, the best of the rounds): `bare` imports MuJoCo and steps "
                  "the model as often as the run; numba's start-up is its import and one "
                  "cached kernel loaded and called.", ""]
        lines += _md(["process", "s", "/ bare"],
                     [[f"`{label}`", f"{t:.2f}", f"{t / bare_s:.1f}"]
                      for label, t in processes.items()])
    return lines


def _table_failures(rows: list[Row]) -> list[str]:
    """Every episode that did not reach its goal, with its reason."""
    body = [[r["sweep"], r["scenario"], _label(r["planner"]) + (f" ({r['variant']})"
                                                                 if r["variant"] else ""),
             r["perception"], r["rung"], r["seed"], r["outcome"], r["reason"]]
            for r in rows if r["outcome"] != "goal"]
    return _md(["sweep", "world", "planner", "perception", "rung", "seed", "outcome",
                   "reason"], body)


def sweep_tables(rows: list[Row]) -> str:
    """The tables of whatever sweeps the rows hold (what ``psomfb-bench`` prints).

    Args:
        rows: results rows.

    Returns:
        Markdown text: per sweep its table, then the failures.
    """
    out = []
    for name in _order((r["sweep"] for r in rows), SWEEPS):
        mine = _select(rows, sweep=name)
        table = {"global": _table_global, "ladder": _table_ladder, "stress": _table_stress,
                 "crowd": _table_crowd,
                 "ablation": lambda rs: _table_ablation(rs, None)}.get(name, _table_default)
        out += [f"sweep {name}: {len(mine)} episodes", "", *table(mine), ""]
    failed = [r for r in rows if r["outcome"] != "goal"]
    if failed:
        out += [*_table_failures(failed), ""]
    return "\n".join(out)


# ---------------------------------------------------------------- figures


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _figure_ratios(rows: list[Row], path: Path, split: str) -> Path | None:
    """Box plots of length / optimum per planner (goals on static worlds)."""
    rows = [r for r in rows if r["length_ratio"] is not None]
    if not rows:
        return None
    groups = _order((r[split] for r in rows), (*RUNGS, *PAPER, "static", "cluttered"))
    planners = _planners(rows)
    fig, ax = plt.subplots(figsize=(8, 3.8), dpi=110)
    width = 0.8 / len(groups)
    for j, g in enumerate(groups):
        data = [[r["length_ratio"] for r in _select(rows, planner=p, **{split: g})] or [np.nan]
                for p in planners]
        pos = np.arange(len(planners)) + (j - (len(groups) - 1) / 2) * width
        box = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                         showfliers=True)
        for patch in box["boxes"]:
            patch.set_facecolor(f"C{j}")
            patch.set_alpha(0.6)
        ax.plot([], [], "s", color=f"C{j}", alpha=0.6, label=g)
    ax.set_xticks(np.arange(len(planners)), [_label(p) for p in planners], rotation=20)
    ax.set_ylabel("length to goal / optimum")
    ax.set_title("static worlds: executed length over the exact optimum (goals)")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7)
    return _save(fig, path)


def _figure_ladder(rows: list[Row], path: Path) -> Path | None:
    """Goal rate against the realism rung, one line per planner."""
    if not rows:
        return None
    rungs = _rungs(rows)
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for p in _planners(rows):
        rates = [100.0 * sum(r["outcome"] == "goal" for r in m) / max(len(m), 1)
                 for m in (_select(rows, planner=p, rung=g) for g in rungs)]
        ax.plot(rungs, rates, marker="o", label=_label(p))
    ax.set_ylabel("goal reached without collision (%)")
    ax.set_xlabel("realism rung")
    ax.set_title("realism ladder: random dynamic worlds and the paper's dynamic scene")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)


def _figure_paths(rows: list[Row], folder: Path) -> list[Path]:
    """The paper scenes' executed paths (seed 0), one line per planner, as in Fig. 11-12."""
    out = []
    for scene in PAPER:
        mine = [r for r in _select(rows, suite=scene) if r.get("path")]
        if not mine:
            continue
        scenario = load_scenario(SCENARIOS / f"{scene.replace('-', '_')}.toml")
        fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
        for c, rad, mv in zip(scenario.motion.center0, scenario.motion.radii,
                              scenario.motion.moving, strict=True):
            ax.add_patch(Circle(c, rad, fc="tab:red" if mv else "0.55", alpha=0.5))
            ax.add_patch(Circle(c, rad + scenario.robot_radius, fc="none", ec="orange",
                                lw=0.7, ls="--"))
        for r in sorted(mine, key=lambda r: PLANNERS.index(r["planner"])
                        if r["planner"] in PLANNERS else 99):
            xs, ys = zip(*r["path"], strict=True)
            ax.plot(xs, ys, lw=1.3, label=f"{_label(r['planner'])} "
                    f"({r['length_to_goal']:.3f} m, {r['outcome']})")
        ax.plot(*scenario.start, "ks")
        ax.plot(*scenario.goal, "g*", ms=12)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
        ax.set_title(f"{scene}: obstacles at t = 0 (inflated: dashed), MuJoCo paths")
        out.append(_save(fig, folder / f"paths_{scene}.png"))
    return out


def _figure_loop(loop: dict[str, Any], path: Path) -> Path:
    """Microseconds per physics step of each loop, beside bare ``mj_step``."""
    labels = ["bare mj_step"]
    values = [1e6 / loop["bare_steps_per_second"]]
    if loop.get("physics_only_steps_per_second"):
        labels.append("physics + sensing\n+ task")
        values.append(1e6 / loop["physics_only_steps_per_second"])
    for label, r in loop["loops"].items():
        if "beside" not in label:
            labels.append(label.replace(" + ", "\n+ "))
            values.append(r["us_per_step"])
    fig, ax = plt.subplots(figsize=(7.5, 3.6), dpi=110)
    ax.bar(range(len(values)), values, color=["0.5"] + ["C0"] * (len(values) - 1))
    ax.axhline(values[0], color="0.3", lw=0.8, ls="--")
    ax.set_xticks(range(len(values)), labels, fontsize=8)
    ax.set_ylabel("us per physics step")
    ax.set_title("the closed loop on the paper's dynamic scene, one process")
    ax.grid(alpha=0.3, axis="y")
    return _save(fig, path)


# ---------------------------------------------------------------- the document


def _load(path: Path) -> Any:
    return json.loads(path.read_text()) if path.exists() else None


def headline(rows: list[Row], run: dict[str, Any]) -> list[str]:
    """The README's table: every planner of the default sweep, and the stress suite.

    Args:
        rows: every row.
        run: the run's machine, date and commit.

    Returns:
        Markdown lines (without the markers).
    """
    default = _select(rows, sweep="default", perception="static")
    stress = _select(rows, sweep="stress")
    n_stress = len({r["index"] for r in stress})
    n_solvable = len({r["index"] for r in stress if r.get("solvable")})
    body = []
    for p in _planners(default):
        mine = _select(default, planner=p)
        paper = [r["length_to_goal"] for r in _select(mine, suite="paper-static")
                 if r["outcome"] == "goal"]
        worlds = [r for r in mine if r["suite"] in ("static", "cluttered")]
        # goals over the episodes on the worlds the clairvoyant planner solves
        st = [bound.bound_cell(_select(stress, planner=p, rung=g)).split(",")[0]
              for g in ("ideal", "realistic") if _select(stress, planner=p, rung=g)]
        body.append([f"`{p}`" + (" (oracle)" if is_oracle(p) else ""), _f(_mean(paper), 3),
                     _goals(_select(mine, suite="paper-dynamic")), _ratio_cell(worlds),
                     _moving_cell(_select(mine, suite="dynamic")), " / ".join(st)])
    head = ["planner", "paper static: length to goal (m)", "paper dynamic: goals",
            "random static worlds: goals, length / optimum", "random dynamic worlds: goals, "
            "collisions", f"stress ({n_stress} worlds, {n_solvable} solvable), ideal / "
            "realistic: goals / solvable"]
    return [*_md(head, body), "",
            f"*`make bench` on {run['cpu']} ({run['cores']} cores), {run['date']}, commit "
            f"{run['commit']}" + (" (a `--quick` run: small sweeps)" if run.get("quick") else "")
            + "; default perception, ideal robot; every table and figure is in "
            "[docs/results.md](docs/results.md).*"]


def results_markdown(logs: Path, docs: Path) -> tuple[str, list[str]]:
    """docs/results.md's text, writing its figures into ``docs``.

    Args:
        logs: the folder ``make bench`` wrote.
        docs: where the document and its figures go.

    Returns:
        ``(markdown, README headline lines)``.
    """
    rows = read_rows(logs / "bench" / "results.jsonl")
    run = _load(logs / "bench" / "run.json") or machine()
    timing = _load(logs / "bench_planner.json")
    loop = _load(logs / "bench_loop.json")
    choice = _load(logs / "bench" / "ablation_choice.json")
    ray = _load(logs / "bench" / "ray_timing.json")
    of = {name: _select(rows, sweep=name) for name in SWEEPS}
    md = ["# Benchmark results", "",
          f"Made by `make bench` on **{run['cpu']}** ({run['cores']} cores), "
          f"{run['date']}, commit `{run['commit']}` (Python {run['python']}, MuJoCo "
          f"{run['mujoco']}, NumPy {run['numpy']})"
          + (f"; `make bench` took {run['seconds'] / 60:.1f} min" if run.get("seconds") else "")
          + (". **A `--quick` run** (2 worlds a suite, 1 seed on the paper scenes, short "
             "timings): it shows the format, not the benchmark's figures" if run.get("quick")
             else "")
          + ". This page is generated (`python -m bench.report`, the last step of `make "
          "bench`) from the results files under `logs/`; how the sweeps are defined and "
          "what each row holds is in [benchmarks.md](benchmarks.md).", "",
          "Lengths are `length_to_goal` (an episode stops within 5 cm of the goal; the "
          "rest is added). The optimum is the exact shortest path among the obstacles at "
          "t = 0 inflated by r_MR plus the 5 cm clearance the path planners keep; on the "
          f"paper's static scene it is 14.5598 m (r_MR alone: {R_MR_OPTIMUM} m). Fitness "
          "is `1 / (length to goal + 0.001)`, as in the paper's Tables 4 and 7. Times "
          "depend on the machine; every other cell is the same on every run of the same "
          "code.", ""]

    def section(title: str, intro: str, lines: list[str] | None) -> None:
        md.extend([f"## {title}", "", intro, ""])
        md.extend(lines if lines else ["*Not in this run's results.*"])
        md.append("")

    def figure(fig: Path | None, alt: str) -> None:
        if fig is not None:
            md.extend([f"![{alt}]({fig.name})", ""])

    def bound_lines(mine: list[Row]) -> None:
        if any("solvable" in r for r in mine):
            md.extend(["Against the clairvoyant bound: per suite, the worlds it solves; "
                       "cells: goals over the episodes on solvable worlds, then the mean "
                       "arrival over the clairvoyant arrival (goals).", "",
                       *bound.bound_table(mine), ""])

    # the default perception's rows (an oracle runs only under it, the first of the sweep)
    default = _select(of["default"], perception="static")
    paper_static = _select(default, suite="paper-static")
    section("The paper's static scene (Table 4's view)",
            "`scripts/bench_planner.py`: the kinematic backend (the paper's own ideal "
            f"simulation), {(timing or {}).get('seeds', '?')} seeds, kernels loaded before "
            "timing.",
            _table_planner(timing) if timing else None)
    section("The paper's static scene in MuJoCo (Table 7's view)",
            "The `default` sweep's episodes on the static scene, default perception.",
            _table_paper_static(paper_static) if paper_static else None)
    paths = _figure_paths(default, docs)
    figure(paths[0] if paths else None, "the paper's static scene: MuJoCo paths")
    section("Perception: every planner under each prior (the `default` sweep)",
            _scope(of["default"]) + " Cells: goals / episodes, then the mean length over "
            "the optimum (static worlds) or the collisions (moving ones).",
            _table_default(of["default"]) if of["default"] else None)
    bound_lines(of["default"])
    figure(_figure_ratios(default, docs / "length_ratio.png", "suite"), "length over optimum")
    if len(paths) > 1:
        md.extend(["The same figure for the dynamic scene (obstacles at t = 0): "
                   "[paths_paper-dynamic.png](paths_paper-dynamic.png).", ""])
    section("`pso-mfb-global` against the others (the `global` sweep)",
            _scope(of["global"]),
            _table_global(of["global"]) if of["global"] else None)
    bound_lines(of["global"])
    figure(_figure_ratios(of["global"], docs / "global_length_ratio.png", "rung"),
           "length over optimum, ideal and realistic")
    pdyn = _select(of["global"], suite="paper-dynamic")
    section("The paper's dynamic scene, episode by episode",
            "From the `global` sweep.", _table_paper_dynamic(pdyn) if pdyn else None)
    section("The realism ladder (the `ladder` sweep)",
            _scope(of["ladder"]) + " The same worlds under more and more of the real "
            "robot: `ideal`; `drive` (1 m/s^2, 0.1 s lag); `sensors` (1 cm "
            "noise, 1 % dropout); `latency` (50 ms sensing, 50 ms planning); `pose` (the "
            "planner's position an estimate, off by 2 cm with a 2 s correlation time); "
            "`realistic`, all of them. Cells: goals / episodes and collisions.",
            _table_ladder(of["ladder"]) if of["ladder"] else None)
    bound_lines(of["ladder"])
    figure(_figure_ladder(of["ladder"], docs / "realism_ladder.png"),
           "goal rate against the realism rung")
    section("Stress (the `stress` sweep)",
            "Random dynamic worlds (4-10 obstacles, 50-100 % of them moving at up to "
            "0.3 m/s, 60 s), each world its own planner seed. " + _scope(of["stress"])
            + " Every episode (of every "
            "sweep) is checked against the collision rule recomputed from its trajectory "
            "on a grid four times finer than the physics step.",
            _table_stress(of["stress"]) if of["stress"] else None)
    if of["stress"]:
        md.extend(["Against the clairvoyant bound (`solvable`, `time_ratio`: "
                   "[benchmarks.md](benchmarks.md)):", "", *bound.stress_lines(of["stress"]),
                   ""])
    section("Crowds (the `crowd` sweep)",
            "Pedestrians (social-force walkers with goals, who react to the robot and to "
            "each other) in CrowdNav's two settings, alternated over the worlds: circle "
            "crossing (people on a 4 m circle walking to the opposite point and back) and "
            "square crossing (from one half of a 10 m square to the other and back), 5 to "
            "20 people walking at 1 m/s; the robot (0.5 m/s at most, the same robot as "
            "everywhere else; CrowdNav's moves at 1 m/s) crosses from 4 m below the centre "
            "to 4 m above it, in 60 s; with `on_contact = \"end\"`, any touch ends the "
            "episode, a person walking into the robot too. "
            + _scope(of["crowd"]) + " CrowdNav's figures (Chen et al. 2019): "
            "the rates of each outcome, the mean time to goal of the successes, the "
            f"discomfort (the share of the time the robot spent within "
            f"{DISCOMFORT_DISTANCE} m of a person, surface to surface, over all the "
            "episodes) and the closest approach to a person (surface to surface; the "
            "mean of the episodes' closest, and the closest of all).",
            _table_crowd(of["crowd"]) if of["crowd"] else None)
    section("What each part of the paper's method contributes (the `ablation` sweep)",
            "Every variant chooses the next waypoint from the same planning states (the "
            f"current points of a PSO-MFB run of the static scene, "
            f"{(choice or {}).get('seeds', '?')} seeds each; `bench/ablation.py`), then "
            "drives worlds in MuJoCo: " + _scope(of["ablation"]) + " Evaluations count "
            "every candidate scored by eq. 6.",
            _table_ablation(of["ablation"], (choice or {}).get("variants"))
            if of["ablation"] else None)
    bound_lines(of["ablation"])
    section("The difficulty-ranked suites (the `ranked` sweep)",
            _scope(of["ranked"]) + " Seeded worlds in three bins of eight, easy to hard "
            "(`bench/ranked.py`): static worlds ranked by the closest obstacle along the "
            "optimal path, dynamic ones by the movers' crossings of it, crowds by their "
            "head count. Cells: goals / episodes, then the mean arrival over the "
            "clairvoyant arrival (goals; none with pedestrians).",
            bound.ranked_table(of["ranked"]) if of["ranked"] else None)
    bounded = [r for r in rows if "solvable" in r]
    section("What each world allows: the clairvoyant bound and difficulty",
            "Every world's facts (benchmarks.md's results file): the clairvoyant planner "
            "([clairvoyant.md](clairvoyant.md)), which knows every mover's future and "
            "plans in space and time at the robot's top speed and the path planners' 5 cm "
            "clearance, and BARN's difficulty metrics ([difficulty.md](difficulty.md)). "
            "The held-out check, over every sweep:",
            bound.held_out_lines(bounded) if bounded else None)
    for name, suite, what in (("stress", "stress", "the stress suite"),
                              ("global", "dynamic", "random dynamic worlds"),
                              ("global", "cluttered", "random cluttered worlds"),
                              ("crowd", "crowd", "crowds"),
                              *(("ranked", f, f"the {f} suite") for f in FAMILIES)):
        mine = [r for r in _select(of[name], suite=suite) if "solvable" in r]
        figure(bound.difficulty_figure(
            mine, f"{what} (the `{name}` sweep): success against difficulty, solid ideal, "
            "dashed realistic", docs / f"difficulty_{suite}.png"),
            f"{what}: success against difficulty")
    if ray:
        section("Ray", "A sweep on the process backend and on local Rays of 1, 2 and 4 "
                "worker processes (the rows compared field by field).", bound.ray_table(ray))
    section("Speed of the closed loop",
            "`scripts/bench_loop.py`: the paper's dynamic scene in one process, the "
            "kernels loaded, each episode's fastest of several rounds, beside a bare "
            "`mj_step` of the same model in the same run.",
            _table_loop(loop) if loop else None)
    if loop:
        figure(_figure_loop(loop, docs / "loop_speed.png"), "microseconds per physics step")
    failed = [r for r in rows if r["outcome"] != "goal"]
    md.extend(["## Every episode that missed its goal", "",
               "<details><summary>" + f"{len(failed)} of {len(rows)} episodes"
               + "</summary>", "", *_table_failures(failed), "", "</details>", ""])
    return "\n".join(md), headline(rows, run) if rows else []


def write_readme_block(readme: Path, lines: list[str]) -> bool:
    """Replace the README's generated block (between :data:`BEGIN` and :data:`END`).

    Args:
        readme: README.md.
        lines: the block's new lines.

    Returns:
        Whether the README had the markers (and was rewritten).
    """
    text = readme.read_text()
    if BEGIN not in text or END not in text or not lines:
        return False
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail)
    return True


def main(argv: list[str] | None = None) -> int:
    """Write docs/results.md, its figures and the README's block.

    Args:
        argv: the command line (None: ``sys.argv``).

    Returns:
        The exit code (0).
    """
    p = argparse.ArgumentParser(description="docs/results.md from make bench's results")
    p.add_argument("--logs", type=Path, default=ROOT / "logs")
    p.add_argument("--docs", type=Path, default=ROOT / "docs")
    p.add_argument("--readme", type=Path, default=ROOT / "README.md",
                   help="the README whose marked block gets the headline table")
    args = p.parse_args(argv)
    args.docs.mkdir(parents=True, exist_ok=True)
    text, block = results_markdown(args.logs, args.docs)
    out = args.docs / "results.md"
    out.write_text(text)
    print(f"written {out}")
    if args.readme.exists() and write_readme_block(args.readme, block):
        print(f"written {args.readme} (the results block)")
    return 0

if __name__ == "__main__":
    sys.exit(main())
