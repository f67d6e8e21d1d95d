"""Reports of a benchmark directory: Planner Arena database, box plots, markdown summary.

- `benchmark.db`: every OMPL log under `logs/` read by OMPL's own `ompl.tools.readBenchmarkLog`
  (the parser of `ompl_benchmark_statistics.py`; tables experiments, plannerConfigs, enums, runs,
  progress, plus its views), ready for plannerarena.org or a local Planner Arena.
- `plots/<set>.png`: box plots of planning time (retrieval included) per set, the shape of the
  paper's Figs. 4-6: planners (or DB mixes) along x, one box per sampler; unsolved runs count at the
  time limit (the dashed line), as in the paper's plots.
- `summary.md`: per set and (planner, sampler): runs, fraction solved, median and mean time
  (unsolved at the limit), and their ratio to the baseline sampler (uniform) with the same planner;
  then, to look at, each set's slowest solved and failed problems with their `firewarp show` command.
"""

from __future__ import annotations

import contextlib
import io
import math
import shlex
import statistics
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from .experiment import ExperimentError, default_label, resolve_path
from .intervals import median_ratio_interval
from .logs import read_csv, run_key, safe_name

COLORS = ("#7f7f7f", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
          "#bcbd22")


def latest_rows(out: Path) -> list[dict]:
    """runs.csv, one row per (set, problem, planner, sampler, seed) (the last one written)."""
    rows = {}
    for row in read_csv(Path(out) / "runs.csv"):
        rows[run_key(row)] = row
    return list(rows.values())


def capped_time(row: dict) -> float:
    """Planning time with unsolved runs at the time limit."""
    limit = float(row["time_limit"])
    if row["solved"] != "1" or not row["time_s"]:
        return limit
    return min(float(row["time_s"]), limit)


# ---------------------------------------------------------------------------------- Planner Arena
def build_database(out: Path, db_path: Path | None = None) -> Path:
    """(Re)build the Planner Arena SQLite database from every log under OUT/logs."""
    from ompl.tools import computeViews, readBenchmarkLog

    out = Path(out)
    db_path = Path(db_path or out / "benchmark.db")
    logs = sorted(str(p) for p in (out / "logs").rglob("*.log"))
    tmp = db_path.with_suffix(".db.tmp")
    tmp.unlink(missing_ok=True)
    with contextlib.redirect_stdout(io.StringIO()):  # readBenchmarkLog prints one line per log/planner
        readBenchmarkLog(str(tmp), logs, False)
        computeViews(str(tmp), False)
    tmp.replace(db_path)
    return db_path


# ---------------------------------------------------------------------------------- plots
def _order(values, preferred):
    seen = [v for v in dict.fromkeys(preferred) if v in values]
    return seen + sorted(v for v in set(values) if v not in seen)


def box_plots(out: Path, rows: list[dict], manifest: dict) -> list[Path]:
    """One PNG per set under OUT/plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    (out / "plots").mkdir(parents=True, exist_ok=True)
    planner_order = [p["name"] for p in manifest.get("planners", [])]
    samplers = manifest.get("samplers", [])
    sampler_order = [s["name"] for s in samplers]
    label_of = {s["name"]: s.get("method") or default_label(s["kind"], s.get("concurrent", False)) for s in samplers}
    group_of = {s["name"]: s.get("group") or label_of[s["name"]] for s in samplers}
    methods = list(dict.fromkeys(label_of[s] for s in sampler_order))
    color = {m: COLORS[i % len(COLORS)] for i, m in enumerate(methods)}
    by_x = manifest.get("plot_x", "planner")
    written = []
    for set_name in _order({r["set"] for r in rows}, [s["name"] for s in manifest.get("sets", [])]):
        here = [r for r in rows if r["set"] == set_name]
        planners = _order({r["planner"] for r in here}, planner_order)
        panels = planners if by_x == "group" else [None]
        boxes = len({(r["planner"], r["sampler"]) for r in here})
        width = max(6.0, 1.8 + 0.42 * boxes)
        fig, axes = plt.subplots(1, len(panels), figsize=(width, 4.2), squeeze=False, sharey=True)
        limit = max(float(r["time_limit"]) for r in here)
        for ax, panel in zip(axes[0], panels):
            sub = [r for r in here if panel is None or r["planner"] == panel]
            if by_x == "planner":
                xs = _order({r["planner"] for r in sub}, planner_order)
                key_x = lambda r: r["planner"]  # noqa: E731
            else:
                xs = _order({group_of.get(r["sampler"], r["sampler"]) for r in sub},
                            [group_of[s] for s in sampler_order])
                key_x = lambda r: group_of.get(r["sampler"], r["sampler"])  # noqa: E731
            data, positions, colors, solved = [], [], [], []
            for i, x in enumerate(xs):
                present = [s for s in sampler_order if any(key_x(r) == x and r["sampler"] == s for r in sub)]
                width = 0.8 / max(1, len(present))
                for j, s in enumerate(present):
                    cell = [r for r in sub if key_x(r) == x and r["sampler"] == s]
                    data.append([capped_time(r) for r in cell])
                    positions.append(i - 0.4 + width * (j + 0.5))
                    colors.append(color[label_of.get(s, s)])
                    solved.append(sum(r["solved"] == "1" for r in cell) / len(cell))
            if data:
                parts = ax.boxplot(data, positions=positions, widths=0.8 / max(1, len(methods)) * 0.85,
                                   patch_artist=True, showfliers=True, flierprops={"markersize": 2.5})
                for patch, c in zip(parts["boxes"], colors):
                    patch.set_facecolor(c)
                    patch.set_alpha(0.8)
                for median in parts["medians"]:
                    median.set_color("black")
                for pos, frac in zip(positions, solved):
                    if frac < 1:
                        ax.annotate(f"{100 * frac:.0f}%", (pos, limit), textcoords="offset points", xytext=(0, 3),
                                    ha="center", fontsize=6)
            ax.axhline(limit, color="grey", linestyle="--", linewidth=0.8)
            ax.set_xticks(range(len(xs)))
            ax.set_xticklabels(xs, fontsize=8)
            ax.set_yscale("log")
            ax.set_xlim(-0.6, len(xs) - 0.4)
            ax.grid(axis="y", which="both", alpha=0.3)
            if panel is not None and len(panels) > 1:
                ax.set_title(panel, fontsize=9)
        axes[0][0].set_ylabel("planning time incl. retrieval (s)")
        if manifest.get("plot_xlabel"):
            for ax in axes[0]:
                ax.set_xlabel(manifest["plot_xlabel"], fontsize=8)
        n_problems = len({r["problem"] for r in here})
        fig.suptitle(f"{manifest.get('name', '')}: {set_name} ({n_problems} problems, "
                     f"{limit:g} s limit; % = solved where < 100%)", fontsize=10)
        handles = [plt.Rectangle((0, 0), 1, 1, facecolor=color[m], alpha=0.8) for m in methods]
        # As many legend entries per row as fit the figure's width (~14 characters per inch at 8 pt).
        per_row = max(1, min(len(methods), int(fig.get_figwidth() * 14 // max(len(m) + 4 for m in methods))))
        legend_rows = -(-len(methods) // per_row)
        fig.legend(handles, methods, loc="lower center", ncol=per_row, fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0.035 + 0.035 * legend_rows, 1, 1))
        path = out / "plots" / f"{safe_name(set_name)}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


# ---------------------------------------------------------------------------------- summary
def summarize(rows: list[dict], manifest: dict) -> dict:
    """{(set, planner, sampler): stats} with ratios to the baseline sampler."""
    cells = defaultdict(list)
    for r in rows:
        cells[(r["set"], r["planner"], r["sampler"])].append(r)
    concurrent = {s["name"] for s in manifest.get("samplers", []) if s.get("concurrent")}
    stats = {}
    for key, cell in cells.items():
        times = [capped_time(r) for r in cell]
        retrieval = [float(r["retrieval_s"]) for r in cell if r.get("retrieval_s")]
        # Search alone (what the experiences buy, apart from what finding them costs); undefined where
        # a concurrent retrieval overlapped the search.
        overlapped = key[2] in concurrent
        search = [t - float(r.get("retrieval_s") or 0) if r["solved"] == "1" else t for r, t in zip(cell, times)]
        stats[key] = {"concurrent": overlapped, "runs": len(cell), "solved": sum(r["solved"] == "1" for r in cell),
                      "problems": len({r["problem"] for r in cell}),
                      "median": statistics.median(times), "mean": statistics.fmean(times),
                      "retrieval_median": statistics.median(retrieval) if retrieval else None,
                      "search_median": None if overlapped else statistics.median(search),
                      "crashes": sum(r["status"] == "crash" for r in cell)}
    baseline = manifest.get("baseline", "uniform")
    for (set_name, planner, sampler), s in stats.items():
        base = stats.get((set_name, planner, baseline))
        s["median_ratio"] = s["median"] / base["median"] if base and base["median"] > 0 else None
        s["mean_ratio"] = s["mean"] / base["mean"] if base and base["mean"] > 0 else None
        s["interval"] = None  # the median ratio's bootstrap interval over problems (bench.intervals)
        if base and sampler != baseline and base["median"] > 0:
            by_problem = [defaultdict(list), defaultdict(list)]
            for runs, group in ((cells[(set_name, planner, sampler)], by_problem[0]),
                                (cells[(set_name, planner, baseline)], by_problem[1])):
                for r in runs:
                    group[r["problem"]].append(capped_time(r))
            s["interval"] = median_ratio_interval(*by_problem)
    return stats


def _ratio(x):
    return "" if x is None or not math.isfinite(x) else f"{x:.2f}×"


def summary_markdown(out: Path, rows: list[dict], manifest: dict, plots: list[Path] = ()) -> str:
    stats = summarize(rows, manifest)
    baseline = manifest.get("baseline", "uniform")
    limit = manifest.get("time_limit")
    lines = [f"# Benchmark `{manifest.get('name', '')}`", ""]
    if manifest.get("description"):
        lines += [manifest["description"], ""]
    paper = manifest.get("paper_time_limit")
    lines += [f"- time limit {limit:g} s per run" + (f" (the paper: {paper:g} s; see scripts/experiments/README.md)"
                                                     if paper else "") + ", retrieval included; "
              f"{manifest.get('seeds', 1)} seed(s) per (problem, planner, sampler), kernel seeds from base seed "
              f"{manifest.get('seed', 1)}; device {manifest.get('device')}, "
              f"backend {manifest.get('backend')}"
              + ("; sensed sets: voxels" if any(e.get("sensed") for e in manifest.get("sets", [])) else "")
              + ("; **--quick**" if manifest.get("is_quick") else ""),
              "- times: median and mean over all runs with unsolved runs counted at the limit (as the box "
              f"plots); ratios: this sampler's time ÷ {baseline}'s with the same planner (< 1 is faster); "
              "[low, high]: the median ratio's 95% bootstrap interval (problems drawn with replacement, each "
              "with all its seeds' runs of both samplers), and its verdict: faster / slower where the whole "
              "interval lies below / above 1, else unclear"]
    for note in manifest.get("notes", []):
        lines.append(f"- {note}")
    lines.append("")
    planner_order = [p["name"] for p in manifest.get("planners", [])]
    sampler_order = [s["name"] for s in manifest.get("samplers", [])]
    for set_name in _order({k[0] for k in stats}, [s["name"] for s in manifest.get("sets", [])]):
        keys = sorted((k for k in stats if k[0] == set_name),
                      key=lambda k: (_index(planner_order, k[1]), _index(sampler_order, k[2])))
        n_problems = max(stats[k]["problems"] for k in keys)
        lines += [f"## {set_name} ({n_problems} problems)", ""]
        sensed = [e for e in manifest.get("sets", []) if e.get("name") == set_name and e.get("sensed")]
        if sensed:
            dataset = sensed[0].get("dataset")
            render = (f"else rendered by the {dataset} cameras" if dataset
                      else "else rendered by the cameras of the dataset its folder names")
            lines += [f"Sensed workspace: each problem's point cloud (its scene_sensedNNNN.npy, {render}; "
                      f"recorded in `sensed/{safe_name(set_name)}/`), voxel collision backend.", ""]
        lines += [f"| planner | sampler | runs | solved | median (s) | mean (s) | median ÷ {baseline} | "
                  f"95% interval | verdict | mean ÷ {baseline} | retrieval median (ms) | median without retrieval (s) |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
        for k in keys:
            s = stats[k]
            retrieval = "" if s["retrieval_median"] is None else f"{1e3 * s['retrieval_median']:.1f}"
            if retrieval and s["concurrent"]:
                retrieval += " (concurrent)"
            crash = f" ({s['crashes']} crashed)" if s["crashes"] else ""
            ci = s["interval"]
            interval, verdict = ("", "") if ci is None else (f"[{ci.low:.2f}, {ci.high:.2f}]", ci.verdict)
            lines.append(f"| {k[1]} | {k[2]} | {s['runs']} | {100 * s['solved'] / s['runs']:.0f}%{crash} | "
                         f"{s['median']:.3f} | {s['mean']:.3f} | {_ratio(s['median_ratio'])} | {interval} | "
                         f"{verdict} | {_ratio(s['mean_ratio'])} | {retrieval} | "
                         f"{'' if s['search_median'] is None else format(s['search_median'], '.3f')} |")
        plot = [p for p in plots if p.stem == safe_name(set_name)]
        if plot:
            lines += ["", f"![{set_name}](plots/{plot[0].name})"]
        lines.append("")
    crashes = [r for r in rows if r["status"] == "crash"]
    if crashes:
        lines += ["## Crashed runs", ""] + [f"- {r['set']}/{r['problem']} {r['planner']}:{r['sampler']} seed "
                                            f"{r['seed']}: {r.get('note', '')}" for r in crashes[:20]] + [""]
    excluded = [r for r in read_csv(Path(out) / "problems.csv") if r["valid"] != "1"]
    if excluded:
        lines += ["## Problems left out (start or goal invalid)", ""]
        lines += [f"- {r['set']} {r['problem']}: {r['reason']}" for r in excluded] + [""]
    lines += to_look_at(rows, manifest)
    return "\n".join(lines)


def to_look_at(rows: list[dict], manifest: dict) -> list[str]:
    """A "To look at" section: per set, its slowest solved run and every failed run, each problem with
    the `firewarp show` command that draws it (the set's path as the manifest names it, resolved)."""
    paths = {s["name"]: s["path"] for s in manifest.get("sets", [])}
    lines = []
    for set_name in _order({r["set"] for r in rows}, list(paths)):
        try:
            where = str(resolve_path(paths[set_name], Path(manifest.get("root", "."))))
        except (KeyError, ExperimentError):
            where = paths.get(set_name, set_name)
        show = lambda problem: f"`firewarp show --problems {shlex.quote(where)} --id {problem}`"  # noqa: E731
        here = [r for r in rows if r["set"] == set_name]
        solved = [r for r in here if r["solved"] == "1" and r["time_s"]]
        failed = defaultdict(list)
        for r in here:
            if r["solved"] != "1":
                failed[int(r["problem"])].append(f"{r['planner']}/{r['sampler']} seed {r['seed']} ({r['status']})")
        if not solved and not failed:
            continue
        lines += [f"### {set_name}", ""]
        if solved:
            r = max(solved, key=lambda r: float(r["time_s"]))
            lines.append(f"- slowest solved: problem {r['problem']}, {r['planner']}/{r['sampler']} seed {r['seed']}, "
                         f"{float(r['time_s']):.3f} s: {show(r['problem'])}")
        for problem in sorted(failed):
            lines.append(f"- failed: problem {problem}, {', '.join(failed[problem])}: {show(problem)}")
        lines.append("")
    return ["## To look at", ""] + lines if lines else []


def _index(order, name):
    return order.index(name) if name in order else len(order)


@dataclass
class Report:
    """What `write_report` wrote: nothing but the row count when OUT has no runs."""

    rows: int
    db: Path | None = None  # the Planner Arena database
    plots: list[Path] = field(default_factory=list)
    summary: Path | None = None


def write_report(out: Path, manifest: dict) -> Report:
    """Database, plots and summary of OUT."""
    out = Path(out)
    rows = latest_rows(out)
    if not rows:
        return Report(0)
    db = build_database(out)
    plots = box_plots(out, rows, manifest)
    (out / "summary.md").write_text(summary_markdown(out, rows, manifest, plots))
    return Report(len(rows), db, plots, out / "summary.md")
