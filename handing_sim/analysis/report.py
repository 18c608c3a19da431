"""Figures of an experiment folder: success ratios with intervals, stacked reactions, and
top-down trajectories of the robot and the target over the hall's walls. They read only the
folder's files, so `handing-sim report DIR` rebuilds them without simulating."""

from __future__ import annotations

import html
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from handing_sim.core import background, results_folder
from handing_sim.core.errors import UserError
from handing_sim.core.geometry import Geometry
from handing_sim.core.reactions import REACTIONS


def _plt():
    import matplotlib

    matplotlib.use("Agg")  # headless: figures are files, never windows
    import matplotlib.pyplot as plt

    return plt


def preload() -> None:
    """Import what the figures need (matplotlib and its headless backend) ahead of the first
    figure (an experiment does it in a thread while its trials run: `core.background`)."""
    _plt()


def condition_order(summary: dict[str, Any], rows: list[dict[str, Any]] = ()) -> list[str]:
    """The conditions in the order they were run (the tested pair first, as the table shows
    them), then any other condition of the records: the order of every figure and table."""
    conds = [*summary.get("tested", []), *summary.get("conditions", {})]
    return list(dict.fromkeys([*conds, *(r["condition"] for r in rows)]))


def success_figure(summary: dict[str, Any], path: Path, title: str = "Success ratio") -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _plt()
    conds = [c for c in condition_order(summary) if c in summary["conditions"]]
    ratios = [summary["conditions"][c]["success_ratio"] or 0.0 for c in conds]
    lo = [r - summary["conditions"][c]["ci95"][0] for r, c in zip(ratios, conds, strict=True)]
    hi = [summary["conditions"][c]["ci95"][1] - r for r, c in zip(ratios, conds, strict=True)]
    fig, ax = plt.subplots(figsize=(2.6 + 1.4 * len(conds), 3.8))
    ax.bar(range(len(conds)), ratios, yerr=[lo, hi], capsize=6, color="#4c72b0")
    counts = [summary["conditions"][c] for c in conds]
    ax.set_xticks(
        range(len(conds)),
        [f"{c}\n{s['received']}/{s['trials']}" for c, s in zip(conds, counts, strict=True)],
    )
    ax.set_ylim(0, 1)
    ax.set_xlabel("condition (received / trials)")
    ax.set_ylabel("success ratio (received / trials)")
    ax.set_title(title)
    ax.legend(
        handles=[
            Patch(color="#4c72b0", label="success ratio"),
            Line2D([], [], color="black", marker="_", ms=10, label="95% Wilson interval"),
        ],
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.0, 1.0),
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def reactions_figure(summary: dict[str, Any], path: Path) -> None:
    plt = _plt()
    conds = [c for c in condition_order(summary) if c in summary["conditions"]]
    colors = ["#1b7837", "#5aae61", "#a6dba0", "#c2a5cf", "#9970ab", "#762a83"]
    fig, ax = plt.subplots(figsize=(2.8 + 1.3 * len(conds), 3.8))
    bottom = np.zeros(len(conds))
    for reaction, color in zip(REACTIONS, colors, strict=True):
        counts = np.array(
            [summary["conditions"][c]["reactions"][reaction.value] for c in conds], dtype=float
        )
        mark = "+" if reaction.received else "-"
        label = f"{mark} {reaction.value.replace('_', ' ')}"
        ax.bar(conds, counts, bottom=bottom, color=color, label=label)
        bottom += counts
    ax.set_xlabel("condition")
    ax.set_ylabel("trials (count)")
    ax.set_title("Reactions of the target")
    ax.legend(
        fontsize=7,
        loc="center left",
        bbox_to_anchor=(1.0, 0.5),
        title="coded reaction\n(+ received the flyer)",
        title_fontsize=7,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


WALKWAY_GREY = "0.9"


def draw_hall(ax: Any, geometry: Geometry) -> None:
    for a, b in geometry.wall_segments():
        ax.plot([a[0], b[0]], [a[1], b[1]], color="black", lw=2)
    for box in geometry.obstacles:
        (cx, cy), (hx, hy) = box.center, box.half_size
        ax.fill(
            [cx - hx, cx + hx, cx + hx, cx - hx], [cy - hy, cy - hy, cy + hy, cy + hy], color="0.6"
        )
    for op in geometry.openings:
        if geometry.has_walkway(op):  # the tracked walkway beyond an end opening, in grey
            x0 = -geometry.length / 2 if op.wall == "west" else geometry.length / 2
            x1 = x0 - geometry.approach if op.wall == "west" else x0 + geometry.approach
            y0, y1 = op.center - op.width / 2, op.center + op.width / 2
            ax.fill([x0, x1, x1, x0], [y0, y0, y1, y1], color=WALKWAY_GREY, zorder=0)
    ax.set_aspect("equal")
    extra = geometry.approach if any(geometry.has_walkway(op) for op in geometry.openings) else 0
    ax.set_xlim(-geometry.length / 2 - 0.5 - extra, geometry.length / 2 + 0.5 + extra)
    ax.set_ylim(-geometry.width / 2 - 0.5, geometry.width / 2 + 0.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def hall_legend_handles(geometry: Geometry) -> list[Any]:
    """Legend entries for what `draw_hall` draws."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Any] = [Line2D([], [], color="black", lw=2, label="wall")]
    if geometry.obstacles:
        handles.append(Patch(color="0.6", label="box (obstacle)"))
    if any(geometry.has_walkway(op) for op in geometry.openings):
        handles.append(
            Patch(color=WALKWAY_GREY, label="walkway beyond an end opening\n(people tracked there)")
        )
    return handles


def trajectories_figure(
    out: Path,
    rows: list[dict[str, Any]],
    geometry: Geometry,
    path: Path,
    per_condition: int = 6,
    order: list[str] | None = None,
) -> None:
    """Robot (solid) and coded target (dashed) paths from gaze start, for the first
    `per_condition` completed trials of each condition (by trial index); the titles say
    which."""
    from matplotlib.lines import Line2D

    from handing_sim.analysis.recording import person_track

    plt = _plt()
    present = {r["condition"] for r in rows}
    conds = [c for c in (order or condition_order({}, rows)) if c in present]
    n = max(1, len(conds))
    fig, axes = plt.subplots(n, 1, figsize=(10, 0.7 + 3.4 * n), squeeze=False)
    for ax, cond in zip(axes[:, 0], conds, strict=False):
        draw_hall(ax, geometry)
        done = sorted(
            (r for r in rows if r["condition"] == cond and r.get("status") == "ok"),
            key=lambda r: r["trial"],
        )
        sample = [
            r for r in done if (out / "trajectories" / f"{cond}_{r['trial']:05d}.npz").exists()
        ][:per_condition]
        handles: list[Any] = []
        for i, r in enumerate(sample):
            color = plt.cm.tab10(i % 10)
            arrays = load_recording(out / "trajectories" / f"{cond}_{r['trial']:05d}.npz")
            start = r.get("t_gazestart") or 0.0
            sel = arrays["t"] >= start
            robot = arrays["robot"][sel]
            ax.plot(robot[:, 0], robot[:, 1], color=color, lw=1.8)
            ax.plot(robot[0, 0], robot[0, 1], "o", color=color, ms=4)
            if r.get("target_person") is not None:
                target = person_track(arrays, r["target_person"])[sel]
                ax.plot(target[:, 0], target[:, 1], "--", color=color, lw=1.2)
            handles.append(
                Line2D([], [], color=color, lw=1.8, label=f"trial {r['trial']}: {r['reaction']}")
            )
        shown = ", ".join(str(r["trial"]) for r in sample) or "none with saved tracks"
        ax.set_title(
            f"{cond}: trials {shown} (the first {len(sample)} of {len(done)} completed trials)",
            fontsize=10,
        )
        style = [
            Line2D([], [], color="0.3", lw=1.8, label="robot"),
            Line2D([], [], color="0.3", lw=0, marker="o", ms=4, label="robot at gaze start"),
            Line2D([], [], color="0.3", lw=1.2, ls="--", label="coded target"),
        ]
        ax.legend(
            handles=handles + style + hall_legend_handles(geometry),
            fontsize=6,
            loc="upper left",
            bbox_to_anchor=(1.0, 1.0),
        )
    fig.suptitle("Paths from the robot's gaze start to the end of the trial", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _speed(t: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Speed (m/s) between consecutive recorded positions, NaN where a position is missing."""
    v = np.full(len(t), np.nan)
    if len(t) > 1:
        v[1:] = np.linalg.norm(np.diff(xy, axis=0), axis=1) / np.diff(t)
    return v


def timeline_figure(record: dict[str, Any], arrays: dict[str, np.ndarray], path: Path) -> None:
    """One trial over time: the coded target's distance to the robot and its speed, the
    robot's speed, the arm's extension, and the robot's phases (with "Please" and the
    handover marked)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from handing_sim.analysis.recording import PHASES, person_track

    plt = _plt()
    t = np.asarray(arrays["t"], dtype=float)
    robot = arrays["robot"][:, :2]
    target = record.get("target_person")
    fig, axes = plt.subplots(4, 1, figsize=(8, 7.2), sharex=True, height_ratios=[3, 3, 2, 1])
    ax_d, ax_v, ax_a, ax_p = axes
    if target is not None:
        xy = person_track(arrays, target)
        ax_d.plot(t, np.linalg.norm(xy - robot, axis=1), color="#d7301f", label="target to robot")
        ax_v.plot(t, _speed(t, xy), color="#d7301f", label="target")
    ax_d.set_ylabel("distance (m)")
    ax_v.plot(t, _speed(t, robot), color="#2166ac", label="robot")
    ax_v.set_ylabel("speed (m/s)")
    ax_a.plot(t, arrays["arm"], color="#b35806", label="arm extension")
    ax_a.set_ylim(-0.05, 1.05)
    ax_a.set_ylabel("arm (0 rest, 1 out)")
    names = [str(s) for s in arrays.get("phase_names", np.asarray(PHASES))]
    phase = arrays.get("phase")
    cmap = plt.cm.tab10
    handles: list[Any] = []
    if phase is not None and len(t):
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
        change = np.flatnonzero(np.diff(phase)) + 1
        starts = np.r_[0, change]
        ends = np.r_[change, len(t)]
        seen: dict[int, Any] = {}
        for a, b in zip(starts, ends, strict=True):
            code = int(phase[a])
            color = cmap(code % 10)
            t1 = t[b - 1] + dt
            ax_p.axvspan(t[a], t1, color=color, alpha=0.8, lw=0)
            seen.setdefault(code, color)
        handles = [Patch(color=c, label=names[k]) for k, c in seen.items()]
    ax_p.set_yticks([])
    ax_p.set_ylabel("phase")
    ax_p.set_xlabel("robot time (s; 0 = start of the flyer pick-up)")
    events: list[Any] = []
    please = (record.get("events") or {}).get("please", [])
    for tp in please:
        for ax in axes:
            ax.axvline(tp, color="#762a83", ls=":", lw=1.2)
    if please:
        events.append(Line2D([], [], color="#762a83", ls=":", label="“Please”"))
    if record.get("t_handover") is not None:
        for ax in axes:
            ax.axvline(record["t_handover"], color="black", ls="--", lw=1)
        events.append(Line2D([], [], color="black", ls="--", label="flyer taken"))
    for ax in (ax_d, ax_v, ax_a):
        lines = ax.get_legend_handles_labels()[0]
        ax.legend(handles=lines + events, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if handles:
        ax_p.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.3))
    who = f"target #{target}" if target is not None else "no target"
    fig.suptitle(
        f"{record['condition']}, trial {record['trial']}: {who}, "
        f"{record.get('reaction') or record.get('status')}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_figures(
    out: Path, summary: dict[str, Any], rows: list[dict[str, Any]], geometry: Geometry
) -> None:
    """The folder's three figures. Where processes fork, the summary's two are drawn in a
    child process while this one draws the trajectories (matplotlib draws in one thread, so
    on two cores the three then take the time of the slowest instead of their sum); what the
    child raises is raised here, and a child that dies leaves its figures to this process."""
    from concurrent.futures.process import BrokenProcessPool

    def trajectories() -> None:
        trajectories_figure(
            out, rows, geometry, out / "trajectories.png", order=condition_order(summary, rows)
        )

    helper = _figure_helper()
    if helper is None:
        summary_figures(summary, out)
        trajectories()
        return
    with helper:
        drawn = helper.submit(summary_figures, summary, out)
        trajectories()
        try:
            drawn.result()
        except BrokenProcessPool:
            summary_figures(summary, out)


def summary_figures(summary: dict[str, Any], out: Path) -> None:
    """success.png and reactions.png, the figures of the summary alone."""
    success_figure(summary, out / "success.png")
    reactions_figure(summary, out / "reactions.png")


def _figure_helper() -> Any:
    """A one-process pool forked from this process (the child inherits matplotlib when this
    process has loaded it), or None on one core or where processes are not forked."""
    import multiprocessing
    import os
    import sys
    from concurrent.futures import ProcessPoolExecutor

    if not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2:
        return None
    background.wait()  # never fork beside a running import
    return ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))


def _cell(x: Any) -> str:
    return html.escape("" if x is None else str(x))


def summary_table_html(summary: dict[str, Any]) -> str:
    """The printed table (reactions per condition, success ratios, tests) as an HTML table."""
    conds = [c for c in condition_order(summary) if c in summary["conditions"]]
    cs = summary["conditions"]
    head = "".join(f"<th>{_cell(c)}</th>" for c in conds)
    lines = [f"<tr><th>reaction</th>{head}</tr>"]
    for reaction in REACTIONS:
        mark = "+" if reaction.received else "&minus;"
        cells = "".join(f"<td>{cs[c]['reactions'][reaction.value]}</td>" for c in conds)
        lines.append(f"<tr><td>{mark} {_cell(reaction.value)}</td>{cells}</tr>")

    def ratio(c: str) -> str:
        s = cs[c]
        if not s["trials"]:
            return "n/a"
        lo, hi = s["ci95"]
        return f"{s['received']}/{s['trials']} {s['success_ratio']:.0%} [{lo:.0%}, {hi:.0%}]"

    rows = [
        ("success (95% Wilson)", ratio),
        ("flyers per hour", lambda c: f"{cs[c]['flyers_per_hour']:.1f}"),
        ("no target / failed", lambda c: f"{cs[c]['no_target']} / {cs[c]['failed']}"),
    ]
    for label, fn in rows:
        cells = "".join(f"<td>{_cell(fn(c))}</td>" for c in conds)
        lines.append(f"<tr class='sum'><td>{label}</td>{cells}</tr>")
    tests = []
    for key, label in (("success_test", "success"), ("avoided_test", "avoided")):
        if key in summary:
            t = summary[key]
            tests.append(
                f"<li>{label}: &chi;&sup2;(1, Yates) = {t['chi2']:.3f}, p = {t['p']:.4f}, "
                f"&phi; = {t['phi']:.3f} ({_cell(' vs '.join(summary.get('tested', [])))})</li>"
            )
    if summary.get("coder_kappa") is not None:
        tests.append(
            f"<li>coder vs ground-truth decisions: &kappa; = {summary['coder_kappa']:.3f}</li>"
        )
    return f"<table>{''.join(lines)}</table><ul>{''.join(tests)}</ul>"


def write_report_html(
    out: Path,
    summary: dict[str, Any],
    rows: list[dict[str, Any]],
    pages: dict[tuple[str, int], Path],
) -> Path:
    """`out`/report.html: the table, the figures in the folder and, per condition, every
    trial with its coded reaction, linked to its replay page where `pages` has one."""
    order = condition_order(summary, rows)
    figures = [
        name
        for name in ("success.png", "reactions.png", "trajectories.png", "compare.png")
        if (out / name).is_file()
    ]
    body = [
        f"<h1>Results: {_cell(summary.get('scenario') or out.name)}</h1>",
        f"<p>Seed {_cell(summary.get('seed'))}, handing-sim {_cell(summary.get('version'))}. "
        "Files: <a href='trials.jsonl'>trials.jsonl</a>, <a href='trials.csv'>trials.csv</a>, "
        "<a href='summary.json'>summary.json</a>.</p>",
        summary_table_html(summary),
        *(f"<p><img src='{n}' alt='{n}'></p>" for n in figures),
        "<h2>Trials</h2><p>Each link opens the trial's replay (a self-contained page).</p>",
    ]
    for cond in order:
        mine = sorted((r for r in rows if r["condition"] == cond), key=lambda r: r["trial"])
        if not mine:
            continue
        items = []
        for r in mine:
            what = r.get("reaction") or r.get("status")
            got = " (received)" if r.get("received") else ""
            text = f"trial {r['trial']}: {_cell(what)}{got}"
            page = pages.get((cond, r["trial"]))
            if page is not None:
                rel = page.relative_to(out).as_posix()
                text = f"<a href='{html.escape(rel)}'>{text}</a>"
            else:
                text += " <span class='dim'>(no saved tracks)</span>"
            items.append(f"<li>{text}</li>")
        body.append(f"<h3>{_cell(cond)}</h3><ul class='trials'>{''.join(items)}</ul>")
    style = (
        "body{font-family:system-ui,sans-serif;margin:16px;color:#222}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;"
        "text-align:right}td:first-child,th:first-child{text-align:left}"
        "tr.sum td{background:#f4f4f4}img{max-width:100%}.dim{color:#888}"
        "ul.trials{columns:3;font-size:0.9em}"
    )
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>handing-sim report</title><style>{style}</style></head><body>"
        + "\n".join(body)
        + "</body></html>\n"
    )
    path = out / "report.html"
    path.write_text(page, encoding="utf-8")
    return path


def load_recording(path: Path) -> dict[str, np.ndarray]:
    """A trial's saved tracks (trajectories/<condition>_<trial>.npz), checked for the arrays
    the coder and the figures read (`t` (T,), `robot` (T, 3), `arm` (T,), `people` (N, 4) of
    finite numbers, steps within the recording); a UserError naming the file when it cannot be
    read or does not fit."""
    try:
        with np.load(path) as data:
            arrays = dict(data)
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise UserError(
            f"{path}: not a readable track file ({exc}); delete it to leave that trial's tracks out"
        ) from None
    if not isinstance(arrays, dict):  # a bare .npy array
        raise UserError(f"{path}: not a track file (one array, not an npz of named arrays)")
    problem = _recording_problem(arrays)
    if problem:
        raise UserError(f"{path}: {problem}; delete it to leave that trial's tracks out")
    return arrays


_RECORDING_SHAPES = {"t": (None,), "robot": (None, 3), "arm": (None,), "people": (None, 4)}


def _recording_problem(arrays: dict[str, np.ndarray]) -> str | None:
    for key, shape in _RECORDING_SHAPES.items():
        if key not in arrays:
            return f"no {key!r} array"
        a = arrays[key]
        if a.dtype.kind not in "fiu" or a.ndim != len(shape):
            return f"{key!r} is {a.dtype} of shape {a.shape}, expected numbers of {len(shape)} axes"
        if any(
            want is not None and have != want for have, want in zip(a.shape, shape, strict=True)
        ):
            return f"{key!r} has shape {a.shape}, expected (n, {shape[-1]})"
        if not np.isfinite(a).all():
            return f"{key!r} holds non-finite values"
    n = len(arrays["t"])
    if n == 0:
        return "an empty recording"
    if len(arrays["robot"]) != n or len(arrays["arm"]) != n:
        lengths = (n, len(arrays["robot"]), len(arrays["arm"]))
        return f"'t', 'robot' and 'arm' differ in length {lengths}"
    steps = arrays["people"][:, 0]
    if len(steps) and (steps.min() < 0 or steps.max() >= n or (steps % 1).any()):
        return "'people' names steps outside the recording"
    return None


def load_rows(out: Path) -> list[dict[str, Any]]:
    """The folder's trial records, each validated against `core.records.TrialRecord` (a line
    that does not fit is a UserError naming the file, the line and the field), one per
    (condition, trial)."""
    return results_folder.load_rows(out)
