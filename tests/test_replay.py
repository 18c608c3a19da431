"""The trial replay: what the 10 Hz recording adds for it (the phase, "Please", the flyer, the
controller's target, G_ready and WayPoint) follows from the simulated trial, and the page it
writes plays in a real browser (Debian's chromium through Selenium): no console error, the
scrubber moves the robot, and the page is not blank."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile

import numpy as np
import pytest

from handing_sim.analysis import replay
from handing_sim.analysis.recording import PHASES, Recording
from handing_sim.cli.main import main
from handing_sim.core.errors import UserError
from handing_sim.sim import scenario
from handing_sim.sim.trial import run_trial

# Trial 8 of seed 3 in the field experiment: the proposed robot hands the flyer over and the
# frontal one does not (measured with the drawn warm-up; the tests below read the outcome from
# each record).
TRIAL, SEED = 8, 3


@pytest.fixture(scope="module")
def trials():
    loaded = scenario.load()
    runs = {c: run_trial(loaded.scenario, c, TRIAL, SEED) for c in ("proposed", "frontal")}
    return loaded, runs


@pytest.fixture(scope="module")
def folder(trials, tmp_path_factory):
    """A results folder as `experiment` leaves it: trials.jsonl, scenario.toml, tracks."""
    loaded, runs = trials
    out = tmp_path_factory.mktemp("replay") / "results"
    (out / "trajectories").mkdir(parents=True)
    (out / "scenario.toml").write_text(loaded.text)
    with (out / "trials.jsonl").open("w") as fh:
        for cond, (record, arrays) in runs.items():
            fh.write(json.dumps(record, sort_keys=True) + "\n")
            np.savez_compressed(replay.track_path(out, cond, TRIAL), **arrays)
    return out


def phases(arrays):
    return np.array([PHASES[i] for i in arrays["phase"]])


def test_the_recording_follows_the_trial(trials):
    loaded, runs = trials
    for record, arrays in runs.values():
        t, ph = arrays["t"], phases(arrays)
        # The pick-up comes first, until the controller's first decision.
        pickup = loaded.scenario.controller.pickup_duration_s
        assert set(ph[t < pickup - 1e-6]) == {"pick-up"}
        assert "pick-up" not in ph[t >= pickup - 1e-6]
        # "Please" is said once, when the arm starts: at the record's t_armstart.
        assert list(t[arrays["please"]]) == pytest.approx(record["events"]["please"])
        assert t[ph == "arm"][0] == pytest.approx(record["t_armstart"])
        # The interaction ends when the target has passed; the post-roll is recorded as such.
        assert ph[-1] == "pass"
        assert t[ph == "pass"][0] == pytest.approx(record["t_end"])
        # The coded target is the controller's target when the arm started.
        assert arrays["target"][np.flatnonzero(ph == "arm")[0]] == record["target_person"]
        # Until the handover the flyer is in the clip of the hand.
        before = t < (record["t_handover"] if record["t_handover"] is not None else np.inf)
        gap = np.linalg.norm(arrays["flyer"][before] - arrays["hand"][before], axis=1)
        assert gap.max() < 0.1
    proposed, frontal = runs["proposed"], runs["frontal"]
    assert proposed[0]["received"] and not frontal[0]["received"]
    # After the handover the flyer is with the target, and the phase says so.
    record, arrays = proposed
    ph, t = phases(arrays), arrays["t"]
    after = np.flatnonzero((t > record["t_handover"]) & (ph != "pass"))
    assert len(after) and set(ph[after]) == {"handover"}
    from handing_sim.analysis.recording import person_track

    target_xy = person_track(arrays, record["target_person"])
    assert np.linalg.norm(arrays["flyer"][after, :2] - target_xy[after], axis=1).max() < 0.8
    # G_ready and WayPoint: the proposed robot plans them while it has a target, 1 m apart
    # (paper IV-B); the frontal approach has neither.
    g, w = arrays["g_ready"], arrays["waypoint"]
    planned = np.isfinite(g[:, 0])
    assert planned.any() and np.array_equal(planned, arrays["target"] >= 0)
    assert np.linalg.norm(g[planned] - w[planned], axis=1) == pytest.approx(1.0, abs=1e-6)
    assert not np.isfinite(frontal[1]["g_ready"]).any()
    assert not np.isfinite(frontal[1]["waypoint"]).any()


def test_a_recording_nobody_follows_has_no_phase_but_the_handover():
    rec = Recording()
    rec.add(0.0, np.zeros(3), 0.0, np.array([4]), np.array([[1.0, 2.0]]))
    rec.add(0.1, np.zeros(3), 0.0, np.zeros(0), np.zeros((0, 2)), handover=True)
    a = rec.arrays()
    assert [PHASES[i] for i in a["phase"]] == ["unknown", "handover"]
    assert np.isnan(a["flyer"]).all() and list(a["target"]) == [-1, -1]
    rec.follow(None)  # what the steps so far were: the pick-up
    assert [PHASES[i] for i in rec.arrays()["phase"]] == ["pick-up", "handover"]


def test_page_data_by_hand():
    """Three steps, two people: rows grouped per step, NaN points left out, the page opens at
    the gaze start, and an old recording without the new arrays still plays."""
    arrays = {
        "t": np.array([0.0, 0.1, 0.2]),
        "robot": np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.5]]),
        "arm": np.array([0.0, 0.5, 1.0]),
        "people": np.array([[0, 3, 1.0, 1.0], [0, 5, 2.0, 2.0], [2, 3, 1.5, 1.25]]),
        "g_ready": np.array([[np.nan, np.nan], [1.0, 2.0], [1.0, 2.0]]),
    }
    record = {"condition": "proposed", "trial": 7, "target_person": 3, "t_gazestart": 0.1}
    geometry = scenario.load().scenario.hall
    data = replay.page_data(record, arrays, geometry)
    assert data["people"] == [[3, 1.0, 1.0, 5, 2.0, 2.0], [], [3, 1.5, 1.25]]
    assert data["g_ready"] == [None, [1.0, 2.0], [1.0, 2.0]]
    assert data["flyer"] == [None, None, None] and data["target"] is None
    assert data["meta"]["start_frame"] == 1 and data["meta"]["target"] == 3
    assert data["phase_names"][data["phase"][0]] == "unknown"
    assert data["hall"]["xmax"] == pytest.approx(
        geometry.length / 2 + replay.MARGIN + geometry.approach
    )


def test_the_page_is_self_contained(folder):
    assert main(["replay", str(folder)]) == 0
    pages = sorted((folder / "replay").glob("*.html"))
    assert [p.stem for p in pages] == [f"frontal_{TRIAL:05d}", f"proposed_{TRIAL:05d}"]
    text = pages[1].read_text()
    assert not re.search(r"<(script|link|img)[^>]+(src|href)=", text)
    assert "http://" not in text and "https://" not in text
    # One script element: the data cannot close it early.
    assert text.count("</script>") == 1
    payload = text.split("const D = ", 1)[1].split(";\n(function", 1)[0]
    data = json.loads(payload)
    assert data["meta"]["condition"] == "proposed" and len(data["t"]) == len(data["robot"])


def test_replay_selection_errors_name_what_the_folder_has(folder):
    with pytest.raises(UserError, match=r"--condition nope; the folder has conditions"):
        replay.select_rows(
            [json.loads(x) for x in (folder / "trials.jsonl").read_text().splitlines()],
            "nope",
        )
    assert main(["replay", str(folder), "--condition", "nope"]) == 2


def _chromium() -> tuple[str, str] | None:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    return (browser, driver) if browser and driver else None


def test_the_replay_plays_in_chromium(folder, tmp_path):
    found = _chromium()
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("CI needs chromium and chromium-driver (.ci/run installs them)")
        pytest.skip("chromium and chromium-driver are not installed (apt-get install them)")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    assert main(["replay", str(folder), "--condition", "proposed"]) == 0
    page = replay.page_path(folder, "proposed", TRIAL)
    options = webdriver.ChromeOptions()
    options.binary_location = found[0]
    for arg in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--window-size=1300,900",
    ):
        options.add_argument(arg)
    profile = tempfile.mkdtemp(dir=tmp_path)
    options.add_argument(f"--user-data-dir={profile}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(found[1]))
    try:
        driver.get(page.as_uri())
        frames = driver.execute_script("return window.replay.frames")
        assert frames == len(np.load(replay.track_path(folder, "proposed", TRIAL))["t"])
        scrub = driver.find_element("id", "scrub")

        def move(k: int) -> list[float]:
            driver.execute_script(
                "arguments[0].value = arguments[1];arguments[0].dispatchEvent(new Event('input'));",
                scrub,
                k,
            )
            assert driver.execute_script("return window.replay.frame()") == k
            return driver.execute_script("return window.replay.robotScreen()")

        # The robot drives during the interaction: at its start and end it stands elsewhere.
        record = json.loads(
            next(x for x in (folder / "trials.jsonl").read_text().splitlines() if '"proposed"' in x)
        )
        t = np.load(replay.track_path(folder, "proposed", TRIAL))["t"]
        k0 = int(np.searchsorted(t, record["t_gazestart"]))
        a, b = move(k0), move(frames - 1)
        assert np.hypot(b[0] - a[0], b[1] - a[1]) > 5.0  # pixels
        assert driver.find_element("id", "phase").text == "phase: pass"
        shot = tmp_path / "replay.png"
        driver.save_screenshot(str(shot))
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == []
    finally:
        driver.quit()
    import matplotlib.image

    pixels = matplotlib.image.imread(shot)
    assert pixels.std() > 0.05  # walls, people and the robot on white: not a blank page
    # The hall's walls are drawn in black.
    assert (pixels[..., :3].max(axis=-1) < 0.1).mean() > 0.001


def test_report_writes_the_page_with_every_replay(folder):
    assert main(["report", str(folder)]) == 0
    text = (folder / "report.html").read_text()
    links = re.findall(r"<a href='(replay/[^']+)'>", text)
    assert links == [f"replay/proposed_{TRIAL:05d}.html", f"replay/frontal_{TRIAL:05d}.html"]
    assert all((folder / link).is_file() for link in links)
    for name in ("trials.csv", "summary.json", "success.png", "trajectories.png"):
        assert (folder / name).is_file()
