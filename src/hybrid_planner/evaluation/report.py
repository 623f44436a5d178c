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


class ReportBuilder:
    """``report.md`` built one record at a time (one pass over a campaign's records, shared
    with the summary and the HTML rows: :class:`~.outputs.CampaignOutputs`). It keeps the
    plots' values (one float per plan and per scenario) and the sections of the first
    ``max_figures`` failures of each kind; the failures past the cap and the errors are
    spilled to temporary files in record order. :meth:`finish` writes the report."""

    def __init__(self, out_dir: str | Path, *, figure_maker: FigureMaker | None = None,
                 max_figures: int = 50) -> None:
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.figure_maker = figure_maker
        self.max_figures = max_figures
        self.times = array("d")
        self.clearances = array("d")
        self.n_records = 0
        self.sections: list[str] = []
        self.shown: dict[str, int] = {}
        self.beyond = 0
        self.any_error = False
        self._beyond_rows = tempfile.TemporaryFile("w+", encoding="utf-8")
        self._error_rows = tempfile.TemporaryFile("w+", encoding="utf-8")

    def add(self, r: Mapping[str, Any]) -> None:
        """One result line."""
        out = self.out
        self.n_records += 1
        self.times.extend(plan_times(r))
        if r.get("outcome") != "error" and isinstance(r.get("min_clearance_m"), (int, float)):
            self.clearances.append(float(r["min_clearance_m"]))
        kind = str(r.get("outcome"))
        if kind == "error":
            self.any_error = True
            self._error_rows.write(f"\n| {r.get('scenario')} | {r.get('seed')} | {_detail(r)} |")
            return
        if kind == "reached_goal":
            return
        if self.shown.get(kind, 0) >= self.max_figures:
            self.beyond += 1
            fig = r.get("figure")
            link = (f"[figure]({fig})" if isinstance(fig, str) and (out / fig).is_file()
                    else "-")
            self._beyond_rows.write(f"\n| {r.get('scenario')} | {r.get('seed')} | {kind} | "
                                    f"{_detail(r)} | {link} |")
            return
        self.shown[kind] = self.shown.get(kind, 0) + 1
        name, seed = str(r.get("scenario")), r.get("seed")
        sections = self.sections
        sections.append(f"### {name} (seed {seed}): {r.get('outcome')}, {_detail(r)}")
        sections.append("")
        fig = r.get("figure")
        if isinstance(fig, str) and (out / fig).is_file():
            sections.append(f"![{name}]({fig})")
        elif self.figure_maker is not None:
            rel = f"{FIGURES_DIR}/{name}-seed{seed}.png"
            (out / FIGURES_DIR).mkdir(exist_ok=True)
            try:
                self.figure_maker(r, out / rel)
                sections.append(f"![{name}]({rel})")
            except Exception as exc:
                sections.append(f"(no figure: {type(exc).__name__}: {exc})")
        else:
            why = r.get("figure_error") or "no figure maker available"
            sections.append(f"(no figure: {why})")
        sections.append("")

    def close(self) -> None:
        """Drop the temporary files (done by :meth:`finish`)."""
        self._beyond_rows.close()
        self._error_rows.close()

    def finish(self, summary: Mapping[str, Any], *, title: str = "Campaign report",
               notes: Sequence[str] = ()) -> Path:
        """Draw the plots and write ``report.md``; returns its path."""
        try:
            return self._write(summary, title, notes)
        finally:
            self.close()

    def _write(self, summary: Mapping[str, Any], title: str, notes: Sequence[str]) -> Path:
        out, times, max_figures = self.out, self.times, self.max_figures
        clearances = np.frombuffer(self.clearances, dtype=float)
        plan_t = np.frombuffer(times, dtype=float)
        _save_hist(out / PLAN_TIME_PNG, plan_t, "plan time (s)",
                   f"{len(times)} plans of {self.n_records} scenarios",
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
            *_call_line(s), "",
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
        lines += self.sections
        if not self.shown:
            lines += ["None.", ""]
        path = out / "report.md"
        with open(path, "w", encoding="utf-8") as f:
            f.write("\n".join(lines))
            if self.beyond:
                f.write(f"\n### {self.beyond} more (past the first {max_figures} of each kind)"
                        "\n\n| scenario | seed | outcome | detail | figure |"
                        "\n|---|---:|---|---|---|")
                self._beyond_rows.seek(0)
                shutil.copyfileobj(self._beyond_rows, f)
                f.write("\n")
            if self.any_error:
                f.write("\n## Errors\n\n| scenario | seed | message |\n|---|---:|---|")
                self._error_rows.seek(0)
                shutil.copyfileobj(self._error_rows, f)
                f.write("\n")
        return path


def write_report(out_dir: str | Path, records: Iterable[Mapping[str, Any]],
                 summary: Mapping[str, Any], *, title: str = "Campaign report",
                 notes: Sequence[str] = (), figure_maker: FigureMaker | None = None,
                 max_figures: int = 50) -> Path:
    """Write ``out_dir/report.md`` and its PNGs; returns the report's path.

    ``records`` is read once and never held. The first ``max_figures`` scenarios of each kind
    of failure (collision, timeout, stopped) get a section with a figure: the one their
    worker drew (``figure`` in the record) or, without one, one ``figure_maker`` makes (a
    re-run each); the report says why when none can be made. Further failures of that kind
    are listed in a table (their worker's figure linked when there is one).
    """
    builder = ReportBuilder(out_dir, figure_maker=figure_maker, max_figures=max_figures)
    try:
        for r in records:
            builder.add(r)
    except BaseException:
        builder.close()
        raise
    return builder.finish(summary, title=title, notes=notes)


def _call_line(s: Mapping[str, Any]) -> list[str]:
    """The plan calls of the closed loop (each call's requests, rungs and retries share one
    real-time budget): their count, largest wall time and how many reached the bound."""
    pc = s.get("plan_call_time_s")
    if not pc or not pc.get("count"):
        return []
    return [f"Plan calls of the closed loop (every request, rung and retry of one call "
            f"together): {pc['count']}, max {_fmt(pc['max'], 4)} s, "
            f"{s.get('plan_calls_over_real_time_limit', 0)} of 1 s or more."]
