"""``report.md`` of a campaign: the outcome table, the plan-time histogram and percentiles,
the min-clearance distribution, and a figure of every scenario that did not reach its goal.

This module is at the edge (it writes files and draws); it uses matplotlib's object API with
the Agg canvas, so it never touches pyplot's global state or the user's backend.
"""

from __future__ import annotations

import shutil
import tempfile
from array import array
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .summary import REAL_TIME_LIMIT_S, plan_times

PLAN_TIME_PNG = "plan_times.png"
CLEARANCE_PNG = "min_clearance.png"
FIGURES_DIR = "figures"
# Makes a figure for a result line that lacks one: (record, path) -> None, raises on failure.
FigureMaker = Callable[[Mapping[str, Any], Path], None]


def _save_hist(path: Path, values: Sequence[float] | np.ndarray, xlabel: str, title: str,
               marker: float | None = None, marker_label: str = "") -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 3.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if len(values):
        ax.hist(np.asarray(values, float), bins=min(50, max(5, len(values) // 4)),
                color="tab:blue", edgecolor="white")
    else:
        ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
    if marker is not None:
        ax.axvline(marker, color="tab:red", ls="--", label=marker_label)
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _fmt(value: Any, digits: int = 3) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _pct(value: Any) -> str:
    return "-" if value is None else f"{100.0 * float(value):.1f} %"


def _detail(r: Mapping[str, Any]) -> str:
    c = r.get("collision")
    if isinstance(c, Mapping):
        return f"with {c.get('with')} at t = {_fmt(c.get('time_s'), 2)} s"
    if r.get("outcome") == "error":
        return str(r.get("error", ""))[:200].replace("|", "\\|")
    return f"sim time {_fmt(r.get('sim_time_s'), 1)} s"


def write_report(out_dir: str | Path, records: Iterable[Mapping[str, Any]],
                 summary: Mapping[str, Any], *, title: str = "Campaign report",
                 notes: Sequence[str] = (), figure_maker: FigureMaker | None = None,
                 max_figures: int = 50) -> Path:
    """Write ``out_dir/report.md`` and its PNGs; returns the report's path.

    ``records`` is read a few times over and never held (a list, or a campaign's
    ``RecordStream`` re-reading ``results.jsonl``). The first ``max_figures`` scenarios of
    each kind of failure (collision, timeout, stopped) get a section with a figure: the one
    their worker drew (``figure`` in the record) or, without one, one ``figure_maker`` makes
    (a re-run each); the report says why when none can be made. Further failures of that kind
    are listed in a table (their worker's figure linked when there is one).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # One pass for the plots' values and the first failures' sections; one more only when
    # failures past the cap or errors are to be listed.
    times = array("d")
    clearance_list = array("d")
    n_records = 0
    sections: list[str] = []
    shown: dict[str, int] = {}
    beyond = 0
    any_error = False
    for r in records:
        n_records += 1
        times.extend(plan_times(r))
        if r.get("outcome") != "error" and isinstance(r.get("min_clearance_m"), (int, float)):
            clearance_list.append(float(r["min_clearance_m"]))
        kind = str(r.get("outcome"))
        any_error = any_error or kind == "error"
        if kind in ("reached_goal", "error"):
            continue
        if shown.get(kind, 0) >= max_figures:
            beyond += 1
            continue
        shown[kind] = shown.get(kind, 0) + 1
        name, seed = str(r.get("scenario")), r.get("seed")
        sections.append(f"### {name} (seed {seed}): {r.get('outcome')}, {_detail(r)}")
        sections.append("")
        fig = r.get("figure")
        if isinstance(fig, str) and (out / fig).is_file():
            sections.append(f"![{name}]({fig})")
        elif figure_maker is not None:
            rel = f"{FIGURES_DIR}/{name}-seed{seed}.png"
            (out / FIGURES_DIR).mkdir(exist_ok=True)
            try:
                figure_maker(r, out / rel)
                sections.append(f"![{name}]({rel})")
            except Exception as exc:
                sections.append(f"(no figure: {type(exc).__name__}: {exc})")
        else:
            why = r.get("figure_error") or "no figure maker available"
            sections.append(f"(no figure: {why})")
        sections.append("")
    clearances = np.frombuffer(clearance_list, dtype=float)
    plan_t = np.frombuffer(times, dtype=float)
    _save_hist(out / PLAN_TIME_PNG, plan_t, "plan time (s)",
               f"{len(times)} plans of {n_records} scenarios",
               REAL_TIME_LIMIT_S if len(times) and plan_t.max() > 0.5 * REAL_TIME_LIMIT_S
               else None, "real-time bound 1 s")
    _save_hist(out / CLEARANCE_PNG, clearances, "min clearance (m)",
               f"smallest ego clearance per scenario ({len(clearances)} scenarios)", 0.0,
               "contact")

    s = summary
    lines = [f"# {title}", ""]
    lines += [f"- {n}" for n in notes]
    if notes:
        lines.append("")
    lines += [
        "## Outcomes", "",
        "| outcome | scenarios |", "|---|---:|",
        f"| reached goal | {s['reached_goal']} |",
        f"| collision | {s['collisions']} |",
        f"| timeout | {s['timeouts']} |",
        f"| stopped | {s['stopped']} |",
        f"| error | {s['errors']} |",
        f"| **total** | **{s['count']}** |", "",
        f"Collision-free rate {_pct(s['collision_free_rate'])}, reached-goal rate "
        f"{_pct(s.get('reached_goal_rate'))} (over the {s['count'] - s['errors']} scenarios "
        "that ran to an outcome).", "",
    ]
    by_env = s.get("by_environment")
    if isinstance(by_env, Mapping):
        lines += ["| environment | count | reached goal | collisions | timeouts | stopped | "
                  "errors | collision-free |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for env, e in by_env.items():
            lines.append(f"| {env} | {e['count']} | {e['reached_goal']} | {e['collisions']} | "
                         f"{e['timeouts']} | {e['stopped']} | {e['errors']} | "
                         f"{_pct(e['collision_free_rate'])} |")
        lines.append("")
    pt = s["plan_time_s"]
    lines += [
        "## Plan time", "",
        f"Every plan of every scenario ({pt['count']} plans); the paper's real-time bound is "
        f"{REAL_TIME_LIMIT_S:g} s, exceeded by {s.get('plans_over_real_time_limit', 0)} plans.",
        "",
        "| mean | p50 | p95 | p99 | max |", "|---:|---:|---:|---:|---:|",
        f"| {_fmt(pt['mean'], 4)} | {_fmt(pt['p50'], 4)} | {_fmt(pt['p95'], 4)} | "
        f"{_fmt(pt['p99'], 4)} | {_fmt(pt['max'], 4)} |", "",
        f"![plan-time histogram]({PLAN_TIME_PNG})", "",
    ]
    mc = s.get("min_clearance_m", {})
    lines += [
        "## Minimum clearance", "",
        "Smallest distance between the ego footprint and any obstacle, vehicle or road "
        "boundary during each run (m).", "",
        "| min | p50 | p95 | max |", "|---:|---:|---:|---:|",
        f"| {_fmt(mc.get('min') if 'min' in mc else None)} | {_fmt(mc.get('p50'))} | "
        f"{_fmt(mc.get('p95'))} | {_fmt(mc.get('max'))} |", "",
        f"![min-clearance distribution]({CLEARANCE_PNG})", "",
    ]

    lines += ["## Scenarios that did not reach their goal", ""]
    lines += sections
    if not shown:
        lines += ["None.", ""]
    path = out / "report.md"
    with open(path, "w", encoding="utf-8") as f, tempfile.TemporaryFile("w+") as errs:
        f.write("\n".join(lines))
        if beyond:
            f.write(f"\n### {beyond} more (past the first {max_figures} of each kind)\n\n"
                    "| scenario | seed | outcome | detail | figure |\n|---|---:|---|---|---|")
        if beyond or any_error:
            seen: dict[str, int] = {}
            for r in records:
                kind = str(r.get("outcome"))
                if kind == "error":
                    errs.write(f"\n| {r.get('scenario')} | {r.get('seed')} | {_detail(r)} |")
                    continue
                if kind == "reached_goal":
                    continue
                seen[kind] = seen.get(kind, 0) + 1
                if seen[kind] <= max_figures:
                    continue
                fig = r.get("figure")
                link = (f"[figure]({fig})" if isinstance(fig, str) and (out / fig).is_file()
                        else "-")
                f.write(f"\n| {r.get('scenario')} | {r.get('seed')} | {kind} | {_detail(r)} | "
                        f"{link} |")
        if beyond:
            f.write("\n")
        if any_error:
            f.write("\n## Errors\n\n| scenario | seed | message |\n|---|---:|---|")
            errs.seek(0)
            shutil.copyfileobj(errs, f)
            f.write("\n")
    return path
