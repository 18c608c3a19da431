"""Figures a paper can use and the report page: every axis labelled (with a unit where it has
one), a legend for every mark, the conditions in the run order everywhere, the trajectories
figure naming its trials, sweep error bars apart; report.html links each trial's replay."""

from __future__ import annotations

import json
import re

import matplotlib.figure
import numpy as np
import pytest

from handing_sim.analysis import report
from handing_sim.analysis.recording import PHASES
from handing_sim.core.reactions import REACTIONS
from handing_sim.sim import scenario

UNIT = re.compile(r"\((m|s|m/s|count|received / trials|0 rest, 1 out)[;)]|\(s; ")


@pytest.fixture
def figures(monkeypatch):
    """The figures saved during a test, still open (all drawn in this process, which the
    figures' helper process would otherwise share: see the test that they draw the same)."""
    monkeypatch.setattr(report, "_figure_helper", lambda: None)
    saved: list[matplotlib.figure.Figure] = []
    original = matplotlib.figure.Figure.savefig

    def capture(self, *args, **kwargs):
        saved.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", capture)
    return saved


def _summary(order=("proposed", "frontal")):
    conds = {}
    for i, c in enumerate(order):
        reactions = {r.value: 0 for r in REACTIONS}
        reactions["kept_walking"], reactions["avoided"] = 3 - i, 1 + i
        conds[c] = {
            "trials": 4,
            "received": 3 - i,
            "success_ratio": (3 - i) / 4,
            "ci95": [0.2 - 0.1 * i, 0.9 - 0.1 * i],
            "reactions": reactions,
            "flyers_per_hour": 50.0 - i,
            "no_target": 0,
            "failed": 0,
        }
    # As summary.json stores it: keys sorted, the run order in "tested".
    return {
        "conditions": dict(sorted(conds.items())),
        "tested": list(order),
        "success_test": {"chi2": 0.5, "p": 0.48, "phi": 0.25},
        "seed": 3,
        "scenario": "field_experiment",
    }


def _arrays(n=30, target=4):
    t = np.arange(n) * 0.1
    people = np.array([[k, target, -3.0 + 0.1 * k, 0.0] for k in range(n)])
    return {
        "t": t,
        "robot": np.column_stack([0.02 * np.arange(n), np.zeros(n), np.zeros(n)]),
        "arm": np.clip(np.linspace(-1, 2, n), 0, 1),
        "people": people,
        "phase": np.array([1] * 5 + [2] * 5 + [4] * 10 + [5] * 10, dtype=np.int8),
        "phase_names": np.asarray(PHASES),
        "please": np.arange(n) == 20,
    }


def _rows():
    rows = []
    for cond in ("proposed", "frontal"):  # the run order; frontal sorts first
        for k in range(3):
            rows.append(
                {
                    "condition": cond,
                    "trial": k,
                    "status": "ok",
                    "reaction": "kept_walking" if k else "avoided",
                    "received": bool(k),
                    "target_person": 4,
                    "t_gazestart": 0.5,
                    "t_handover": 2.2 if k else None,
                    "events": {"please": [2.0]},
                }
            )
    return rows


@pytest.fixture
def folder(tmp_path):
    out = tmp_path / "results"
    (out / "trajectories").mkdir(parents=True)
    for r in _rows():
        if r["trial"] < 2:  # trial 2 has no saved tracks
            np.savez(out / "trajectories" / f"{r['condition']}_{r['trial']:05d}.npz", **_arrays())
    (out / "trials.jsonl").write_text("".join(json.dumps(r) + "\n" for r in _rows()))
    return out


def _check_labelled(fig):
    for ax in fig.axes:
        if not ax.get_visible() or not (ax.lines or ax.patches or ax.collections):
            continue
        assert ax.get_xlabel() or ax.get_shared_x_axes().get_siblings(ax) != [ax]
        assert ax.get_ylabel(), f"axis without a y label in {fig}"
        assert ax.get_legend() is not None, f"marks without a legend: {ax.get_title()!r}"


def test_the_figures_helper_process_draws_what_this_process_draws(folder, tmp_path, monkeypatch):
    """The summary's figures drawn in a forked helper process beside the trajectories are the
    same files, byte for byte, as all three drawn here one after another."""
    import shutil

    geometry = scenario.load().scenario.hall
    alone = tmp_path / "alone"
    shutil.copytree(folder, alone)
    report.write_figures(folder, _summary(), _rows(), geometry)
    with monkeypatch.context() as m:
        m.setattr(report, "_figure_helper", lambda: None)
        report.write_figures(alone, _summary(), _rows(), geometry)
    for name in ("success.png", "reactions.png", "trajectories.png"):
        assert (folder / name).read_bytes() == (alone / name).read_bytes(), name


def test_a_failure_in_the_figures_helper_process_is_raised_here(folder):
    """What the helper process raises (here: a summary without its intervals, which only the
    success figure reads) reaches the caller, and the trajectories are drawn all the same."""
    geometry = scenario.load().scenario.hall
    summary = _summary()
    del summary["conditions"]["frontal"]["ci95"]
    with pytest.raises(KeyError, match="ci95"):
        report.write_figures(folder, summary, _rows(), geometry)
    assert (folder / "trajectories.png").is_file()


def test_condition_order_is_the_run_order():
    assert report.condition_order(_summary()) == ["proposed", "frontal"]
    rows = [{"condition": "a"}, {"condition": "frontal"}]
    assert report.condition_order(_summary(), rows) == ["proposed", "frontal", "a"]
    assert report.condition_order({}, rows) == ["a", "frontal"]


def test_experiment_figures_are_labelled_and_in_run_order(folder, figures):
    geometry = scenario.load().scenario.hall
    report.write_figures(folder, _summary(), _rows(), geometry)
    success, reactions, paths = figures
    for fig in figures:
        _check_labelled(fig)
    ticks = [t.get_text() for t in success.axes[0].get_xticklabels()]
    assert ticks == ["proposed\n3/4", "frontal\n2/4"]
    assert [t.get_text() for t in reactions.axes[0].get_xticklabels()] == ["proposed", "frontal"]
    assert success.axes[0].get_ylabel() == "success ratio (received / trials)"
    assert reactions.axes[0].get_ylabel() == "trials (count)"
    # One panel per condition in the run order; each names the trials it shows (those with
    # saved tracks) and the legend explains the grey walkways.
    titles = [ax.get_title() for ax in paths.axes]
    assert titles[0].startswith("proposed: trials 0, 1 (the first 2 of 3 completed")
    assert titles[1].startswith("frontal: trials 0, 1")
    for ax in paths.axes:
        assert (ax.get_xlabel(), ax.get_ylabel()) == ("x (m)", "y (m)")
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any(label.startswith("walkway beyond an end opening") for label in labels)
        assert "trial 0: avoided" in labels and "coded target" in labels


def test_timeline_figure(tmp_path, figures):
    record = _rows()[1]
    report.timeline_figure(record, _arrays(), tmp_path / "timeline.png")
    (fig,) = figures
    _check_labelled(fig)
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert ylabels == ["distance (m)", "speed (m/s)", "arm (0 rest, 1 out)", "phase"]
    assert fig.axes[-1].get_xlabel().startswith("robot time (s")
    phases = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert phases == ["pick-up", "waiting", "approach", "arm"]
    # On the line y = 0 the target walks 0.1 m per step toward a robot creeping 0.02 m away.
    distance = fig.axes[0].lines[0].get_ydata()
    assert np.diff(distance) == pytest.approx(np.full(29, -0.08))
    assert (tmp_path / "timeline.png").stat().st_size > 1000


def test_sweep_error_bars_do_not_overlap(tmp_path, figures):
    from handing_sim.studies.sweep import _figure, key_unit

    rows = []
    for cond in ("proposed", "frontal"):
        for v in (0.5, 1.0, 1.5):
            rows.append(
                {"x": v, "condition": cond, "success_ratio": 0.5, "ci_low": 0.2, "ci_high": 0.8}
            )
    _figure(rows, "x", ("proposed", "frontal"), tmp_path / "sweep.png", "m")
    (fig,) = figures
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (m)"
    xs = [line.get_xdata() for line in ax.lines if line.get_marker() == "o"]
    assert len(xs) == 2
    # At every swept value the two conditions' bars stand apart, each within its value's cell.
    gap = np.asarray(xs[1]) - np.asarray(xs[0])
    assert (np.abs(gap) > 0.05).all() and (np.abs(gap) < 0.5).all()
    assert key_unit(scenario.load().scenario, "trial.warmup_s") == "s"
    assert key_unit(scenario.load().scenario, "model.decision.beta0") != ""


def test_report_html_links_every_replay(folder):
    rows = _rows()
    pages = {
        (r["condition"], r["trial"]): folder / "replay" / f"{r['condition']}_{r['trial']:05d}.html"
        for r in rows
        if r["trial"] < 2
    }
    page = report.write_report_html(folder, _summary(), rows, pages)
    text = page.read_text()
    links = re.findall(r"<a href='(replay/[^']+)'>([^<]+)</a>", text)
    assert links[0] == ("replay/proposed_00000.html", "trial 0: avoided")
    assert ("replay/frontal_00001.html", "trial 1: kept_walking (received)") in links
    assert len(links) == 4
    assert text.count("(no saved tracks)") == 2
    # The table: the run order, the counts and the test.
    assert text.index("<th>proposed</th>") < text.index("<th>frontal</th>")
    assert "3/4 75% [20%, 90%]" in text and "p = 0.4800" in text
