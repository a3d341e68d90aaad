"""`quadavoid fly`: flight.json numbers, outputs, errors."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from quadavoid.cli import app

KEYS = (
    "status", "success", "collision", "min_clearance_m", "path_length_m", "straight_line_m",
    "time_s", "stages", "vision_frames", "vision_failures", "final_error_m",
)  # fmt: skip


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    out = tmp_path_factory.mktemp("fly") / "run"
    args = ["fly", "--scene", "empty", "--vision", "oracle", "--out", str(out), "--json"]
    return out, CliRunner().invoke(app, args)


def test_fly_empty_reports_the_arrival(flown):
    out, result = flown
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    for key in KEYS:
        assert key in report
    assert report["status"] == "reached" and report["success"] and not report["collision"]
    assert report["final_error_m"] < 0.2
    assert report["time_s"] == pytest.approx(23.44, abs=0.5)
    assert 31.0 < report["path_length_m"] < 31.6
    assert report["straight_line_m"] == pytest.approx(3 + 20 * 2**0.5)
    assert report["min_clearance_m"] is None  # no obstacle in the empty scene
    saved = json.loads((out / "flight.json").read_text())
    for key in KEYS:
        assert saved[key] == report[key]


def test_fly_writes_the_trajectory(flown):
    out, result = flown
    report = json.loads(result.stdout)
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows[0]["stage"] == "OA" and rows[-1]["stage"] == "AB"
    last = rows[-1]
    assert float(last["x_m"]) == pytest.approx(20.0, abs=0.2)
    assert float(last["y_m"]) == pytest.approx(20.0, abs=0.2)
    assert float(last["z_m"]) == pytest.approx(3.0, abs=0.05)
    # Written at 100 Hz from the 1 kHz log, ending on the flight's last step.
    assert float(rows[0]["t_s"]) == 0.0 and float(rows[1]["t_s"]) == pytest.approx(0.01)
    assert float(last["t_s"]) == pytest.approx(report["time_s"], abs=1e-6)
    # every column but the stage and the waypoint index carries its unit
    assert len(rows[0]) == 31
    assert [c for c in rows[0] if "_" not in c] == ["stage", "waypoint"]
    assert {"vx_m_s", "yaw_rad", "p_rad_s", "omega1_rad_s", "U1_N", "U2_N_m", "V4_V"} <= set(
        rows[0]
    )


def test_fly_demo_points_avoids_and_plots(tmp_path):
    rrd = tmp_path / "flight.rrd"
    result = CliRunner().invoke(
        app,
        [
            "fly",
            "--scene",
            "demo",
            "--vision",
            "points",
            "--out",
            str(tmp_path),
            "--plot",
            "--rerun",
            str(rrd),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["success"] and not report["collision"]
    assert report["min_clearance_m"] >= 0.5
    assert report["path_length_m"] <= 1.3 * report["straight_line_m"]
    assert set(report["stages"]) >= {"OA", "BC", "CD"}
    assert report["vision_frames"] > 100
    png = (tmp_path / "trajectory.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert rrd.stat().st_size > 10_000


def test_straight_baseline_collides_and_exits_1(tmp_path):
    result = CliRunner().invoke(
        app,
        [
            "fly",
            "--scene",
            "demo",
            "--vision",
            "oracle",
            "--controller",
            "none",
            "--out",
            str(tmp_path),
            "--json",
        ],
    )
    assert result.exit_code == 1
    report = json.loads(result.stdout)
    assert report["collision"] and not report["success"] and report["status"] == "collided"


def _one_line_error(result, fragment):
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], result.stderr


def test_fly_bad_input_writes_nothing(flown, tmp_path):
    out, _ = flown
    _one_line_error(
        CliRunner().invoke(app, ["fly", "--scene", "empty", "--out", str(out)]), "--force"
    )
    new = tmp_path / "new"
    _one_line_error(
        CliRunner().invoke(app, ["fly", "--scene", "forest", "--out", str(new)]),
        "built-in scenes: demo",
    )
    _one_line_error(
        CliRunner().invoke(app, ["fly", "--vision", "sonar", "--out", str(new)]), "unknown vision"
    )
    _one_line_error(
        CliRunner().invoke(app, ["fly", "--controller", "magic", "--out", str(new)]),
        "unknown controller",
    )
    _one_line_error(
        CliRunner().invoke(app, ["fly", "--correspondences", "orb", "--out", str(new)]),
        "--correspondences",
    )
    bad = tmp_path / "bad.toml"
    from importlib import resources

    demo = (resources.files("quadavoid.datasets") / "scenes" / "demo.toml").read_text()
    bad.write_text(demo.replace("size = [2.0, 2.0, 4.0]", "size = [2.0, 2.0, -4.0]"))
    _one_line_error(
        CliRunner().invoke(app, ["fly", "--scene", str(bad), "--out", str(new)]), "size"
    )
    inside = tmp_path / "inside.toml"
    inside.write_text(demo.replace("center = [10.0, 10.0, 2.0]", "center = [20.0, 20.0, 2.0]"))
    _one_line_error(
        CliRunner().invoke(
            app, ["fly", "--scene", str(inside), "--vision", "oracle", "--out", str(new)]
        ),
        "inside an obstacle",
    )
    assert not new.exists()


@pytest.mark.slow
def test_fly_with_rendered_vision_loads_no_library_it_does_not_use(tmp_path):
    # The flight's start-up is part of its real-time factor: open3d, pycolmap, rerun and
    # matplotlib (reconstruction, recording, figures) stay unloaded unless asked for.
    import subprocess
    import sys

    heavy = ("open3d", "pycolmap", "rerun", "matplotlib", "skfuzzy", "sklearn", "pandas")
    code = (
        "import atexit, sys; from quadavoid.cli import main; "
        f"atexit.register(lambda: print('loaded', [m for m in {heavy!r} if m in sys.modules])); "
        f"main(['fly', '--scene', 'demo', '--vision', 'render', '--timeout', '3', "
        f"'--out', {str(tmp_path / 'run')!r}, '--json'])"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout.strip().splitlines()[-1] == "loaded []", done.stderr
    report = json.loads(done.stdout[: done.stdout.rindex("loaded")])
    assert report["status"] == "timeout" and report["vision_frames"] > 0  # it flew and looked
