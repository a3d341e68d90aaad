"""The ``quadavoid`` command line: map flags to options, call one action, render its report.

The actions live in the packages (``*.actions``, ``viewer``). Every command: ``-h`` with
examples; ``--json`` prints one object on stdout (``{"error": ...}`` on failure); bad input is
one plain line on stderr and exit 2, Ctrl-C / SIGTERM exit 130 / 143 leaving nothing behind, a
bug is one line (traceback with ``--debug``); libraries stay quiet unless ``-v``; outputs are
published whole, never over an existing one without ``--force``. Heavy imports are local.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import sys
from pathlib import Path
from typing import Any

import typer
from rich.console import Console
from rich.text import Text

from quadavoid import __version__
from quadavoid import terminal as term
from quadavoid.terminal import Terminated, fmt, print_json

app = typer.Typer(
    name="quadavoid",
    help="Monocular see-and-avoid for quadcopters: calibrate a camera, reconstruct obstacles, "
    "fly the fuzzy avoidance controller in simulation.",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion (bash, zsh, fish, pwsh)
    pretty_exceptions_enable=False,
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
)
dataset_app = typer.Typer(
    help="Scenes: list and fetch public datasets, import, render synthetic ones, inspect, verify.",
    no_args_is_help=True,
)
app.add_typer(dataset_app, name="dataset")
console = Console(highlight=False, markup=False)  # user data (paths) is never markup
Opt, Arg = typer.Option, typer.Argument


settings = term.settings  # the global flags
cli_errors, fail = term.cli_errors, term.fail


def _show_version(value: bool) -> None:
    if value:
        sys.stdout.write(f"quadavoid {__version__}\n")
        raise typer.Exit()


@app.callback()
def _root(
    verbose: bool = Opt(False, "--verbose", "-v", help="Show the libraries' own logs."),
    quiet: bool = Opt(False, "--quiet", "-q", help="No progress on stderr."),
    debug: bool = Opt(False, "--debug", help="Show the traceback of an internal error."),
    version: bool = Opt(False, "--version", callback=_show_version, is_eager=True),
) -> None:
    """Monocular see-and-avoid for quadcopters."""
    settings.verbose, settings.quiet = verbose, quiet
    settings.debug = debug or os.environ.get("QUADAVOID_DEBUG", "") not in ("", "0")


json_opt = functools.partial(Opt, False, "--json", help="Print one JSON object on stdout.")
force_opt = functools.partial(Opt, False, "--force", help="Overwrite existing outputs.")
format_opt = functools.partial(Opt, None, "--format", help="Reader: kitti, middlebury, vgg, euroc…")
camera_opt = functools.partial(
    Opt,
    None,
    "--camera",
    help="Camera file (OpenCV, COLMAP cameras.txt, ROS) replacing the dataset's.",
)

start_opt = functools.partial(Opt, 0, "--start", help="First frame (of a video or folder).")
end_opt = functools.partial(Opt, None, "--end", help="Stop before this frame.")
every_opt = functools.partial(Opt, 1, "--every", help="Keep one frame in N.")


def video_frames(start: int, end: int | None, every: int) -> Any:
    """The frame choice of a video or folder scene (None: every frame)."""
    from quadavoid.datasets.video import VideoFrames

    chosen = VideoFrames(start, end, every)
    return None if chosen.is_default else chosen


def progress(json_out: bool) -> term.ProgressView:
    return term.ProgressView(enabled=not (json_out or settings.quiet))


def wrote(outputs: dict[str, str]) -> None:
    for kind, path in outputs.items():
        console.print(f"wrote {kind}: {path}")


@app.command(
    epilog="Examples:\n\n  quadavoid calibrate photos/ --board 9x6 --square 0.025 --out camera.yaml"
    "\n\n  quadavoid calibrate 'photos/left*.jpg' --fix-aspect --max-view-error 1.0 --json\n\n"
    "  quadavoid calibrate --demo --out demo_camera.yaml   (built-in synthetic views)\n\n"
    "  quadavoid calibrate photos/ --format colmap --out sparse/cameras.txt",
)
@cli_errors({"square_m": "--square", "max_view_error_px": "--max-view-error", "images": "IMAGES"})
def calibrate(
    images: list[str] = Arg(None, help="Image files, folders or glob patterns.", show_default=0),
    board: str = Opt("9x6", help="Inner corners as COLSxROWS."),
    square: float = Opt(0.025, help="Square side, m (sets the extrinsics' unit)."),
    out: Path = Opt(Path("camera.yaml"), "--out", "-o", help="Camera file to write."),
    format: str = Opt(
        "opencv", help="opencv (YAML/XML/JSON by suffix), colmap (cameras.txt), ros."
    ),
    fix_aspect: bool = Opt(False, "--fix-aspect", help="Force fx = fy."),
    max_view_error: float = Opt(None, help="Drop views above this RMS (px) and recalibrate."),
    skip_bad: bool = Opt(False, "--skip-bad", help="Skip unreadable images, a warning each."),
    demo: bool = Opt(False, "--demo", help="Calibrate built-in synthetic views (known truth)."),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """Calibrate a camera from chessboard photos (OpenCV's model: K and k1 k2 p1 p2 k3)."""
    from quadavoid.calib.actions import CalibrateOptions
    from quadavoid.calib.actions import calibrate as action

    options = CalibrateOptions(
        tuple(Path(p) for p in images or ()), demo, term.parse_board(board, "--board"), square, out,
        fix_aspect, max_view_error, skip_bad, force, format,
    )  # fmt: skip
    with progress(json_out) as view:
        report = action(options, view)
    for warning in report.warnings:
        sys.stderr.write(f"warning: {warning}\n")
    if json_out:
        return print_json(report.to_dict())
    r = report.result
    rows = [[v.name, "yes" if v.used else "no", fmt(v.rms_px, ".3f"), v.note] for v in r.views]
    term.show_table(console, "views", ["view", "used", "RMS px", "note"], rows)
    for label, cam in (("estimate", r.camera), ("ground truth", report.ground_truth)):
        if cam is not None:
            dist = " ".join(f"{d:+.4f}" for d in cam.dist)
            console.print(
                f"{label:<13} fx {cam.fx:.2f}  fy {cam.fy:.2f}  cx {cam.cx:.2f}  cy {cam.cy:.2f}"
                f"  dist {dist}"
            )
    console.print(f"RMS {r.rms_px:.3f} px over {r.views_used} views; wrote {report.out}")


@dataset_app.command("list", epilog="Examples:\n\n  quadavoid dataset list --json")
@cli_errors()
def dataset_list(json_out: bool = json_opt()) -> None:
    """Show the known public datasets and the built-in synthetic scenes."""
    from quadavoid.datasets.actions import list_datasets

    report = list_datasets()
    if json_out:
        return print_json(report.to_dict())
    rows = [
        [e["name"], e["size"], e["license"], "yes" if e["checksums_recorded"] else "no"]
        for e in report.datasets
    ]
    term.show_table(console, "public datasets", ["name", "size", "license", "checksums"], rows)
    for e in report.datasets:
        console.print(f"{e['name']}: {e['title']} — {e['origin']}")
    console.print("built-in synthetic scenes: " + ", ".join(report.synthetic_scenes))


@dataset_app.command(
    "fetch",
    epilog="Examples:\n\n  quadavoid dataset fetch middlebury-templering --data-dir ~/data\n\n"
    "  quadavoid dataset fetch kitti-odometry --data-dir ~/data --mirror http://mirror.local/",
)
@cli_errors()
def dataset_fetch(
    name: str = Arg(..., help="Registry name (see 'quadavoid dataset list')."),
    data_dir: Path = Opt(..., "--data-dir", envvar="QUADAVOID_DATA", help="Where datasets live."),
    mirror: str = Opt(None, help="Base URL serving the same archives (same checksums)."),
    allow_unverified: bool = Opt(False, "--allow-unverified", help="Accept unrecorded sums."),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """Download a public dataset, verify its checksums and unpack it atomically."""
    from quadavoid.datasets.actions import FetchOptions, fetch

    with progress(json_out) as view:
        report = fetch(FetchOptions(name, data_dir, mirror, allow_unverified, force), view)
    if json_out:
        return print_json(report.to_dict())
    for a in report.archives:
        state = "verified" if a["verified"] else "unverified"
        console.print(f"{a['url']}  sha256 {a['sha256']}  {state}")
    console.print(f"unpacked into {report.path} (format {report.format})")


@dataset_app.command(
    "import",
    epilog="Examples:\n\n  quadavoid dataset import ../shared/datasets/middlebury_templeRing"
    " --out temple\n\n  quadavoid dataset import photos/ --camera camera.yaml --out corridor\n\n"
    "  quadavoid dataset import flight.mp4 --camera camera.yaml --every 5 --out flight",
)
@cli_errors({"source": "SOURCE"})
def dataset_import(
    source: Path = Arg(..., help="A dataset folder in any known layout, or a video file."),
    out: Path = Opt(..., "--out", "-o", help="Folder to write the normalized scene."),
    format: str = format_opt(),
    camera: Path = camera_opt(),
    start: int = start_opt(),
    end: int = end_opt(),
    every: int = every_opt(),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """Convert a dataset into the normalized layout (scene.json, camera.yaml, images/)."""
    from quadavoid.datasets.actions import ImportOptions, import_scene

    with progress(json_out) as view:
        video = video_frames(start, end, every)
        report = import_scene(ImportOptions(source, out, format, camera, force, video), view)
    if json_out:
        return print_json(report.to_dict())
    console.print(f"wrote {out}: {report.frames} frames from {report.source_format} ({source})")


@dataset_app.command(
    "synth",
    epilog="Examples:\n\n  quadavoid dataset synth --scene demo --out demo_scene\n\n"
    "  quadavoid dataset synth --scene my_world.toml --count 80 --noise 0 --out clean",
)
@cli_errors({"noise_sigma": "--noise", "blur_sigma": "--blur", "frames": "--count"})
def dataset_synth(
    out: Path = Opt(..., "--out", "-o", help="Folder to write the scene."),
    scene: str = Opt("demo", help="Built-in scene name or a .toml scene file."),
    count: int = Opt(None, help="Number of frames along the path (default: the file's)."),
    frames: int = Opt(None, hidden=True),  # the old name of --count, still read
    noise: float = Opt(1.5, help="Pixel noise sigma, grey levels."),
    blur: float = Opt(0.0, help="Gaussian blur sigma, pixels."),
    seed: int = Opt(0, help="Seed of the pixel noise."),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """Render a synthetic sequence with exact poses and per-pixel true depth."""
    from quadavoid.datasets.actions import SynthOptions, synth

    with progress(json_out) as view:
        count = count if frames is None else frames
        report = synth(SynthOptions(out, scene, count, noise, blur, seed, force), view)
    if json_out:
        return print_json(report.to_dict())
    console.print(f"wrote {out}: {report.frames} frames ({report.description})")


@dataset_app.command("info", epilog="Examples:\n\n  quadavoid dataset info demo_scene --json")
@cli_errors({"path": "PATH"})
def dataset_info(
    path: Path = Arg(..., help="A scene folder."),
    format: str = format_opt(),
    camera: Path = camera_opt(),
    json_out: bool = json_opt(),
) -> None:
    """Print what a scene holds: frames, camera, poses, timestamps, IMU, points."""
    from quadavoid.datasets.actions import SceneOptions, info

    summary = info(SceneOptions(path, format, camera)).to_dict()
    if json_out:
        return print_json(summary)
    rows = [[k, json.dumps(v) if isinstance(v, dict | list) else v] for k, v in summary.items()]
    term.show_table(console, str(path), ["key", "value"], rows)


@dataset_app.command("verify", epilog="Examples:\n\n  quadavoid dataset verify temple --json")
@cli_errors({"path": "PATH"})
def dataset_verify(
    path: Path = Arg(..., help="A scene folder."),
    format: str = format_opt(),
    camera: Path = camera_opt(),
    json_out: bool = json_opt(),
) -> None:
    """Check every frame decodes at the camera's size, poses are finite, checksums match."""
    from quadavoid.datasets.actions import SceneOptions, verify

    with progress(json_out) as view:
        report = verify(SceneOptions(path, format, camera), view)
    if json_out:
        print_json(report.to_dict())
    else:
        console.print(
            f"{'ok' if report.ok else 'FAILED'}: {report.frames} frames ({report.format}), "
            f"{report.checksums_checked} checksums checked, {len(report.problems)} problems"
        )
    if not report.ok:  # the scene is bad input for every later stage
        raise fail(f"{path}: {len(report.problems)} problems, first: {report.problems[0]}")


@app.command(
    epilog="Examples:\n\n  quadavoid fly --scene demo --out runs/demo --plot\n\n"
    "  quadavoid fly --scene demo --vision points --controller potential --out runs/pf --json\n\n"
    "  quadavoid fly --scene my_world.toml --wind gusts --wind-speed 2 --seed 3 --out runs/w\n\n"
    "  quadavoid fly --scene ../shared/datasets/kitti_odometry_07_frames0000-0059 --frames 30:32"
    " --out runs/kitti\n\n  quadavoid fly --scene rec/ --start-frame 10 --goal frame:40 --plot"
    " --out runs/real\n\nExit code 0 when the goal was reached without collision, 1 otherwise "
    "(flight.json says why), 2 on bad input.",
)
@cli_errors(
    {"camera_rate_hz": "--camera-rate", "timeout_s": "--timeout", "baseline_m": "--baseline",
     "goal_distance_m": "--goal-distance", "speed_m_s": "--wind-speed", "kind": "--wind",
     "start_frame": "--start-frame", "goal_frame": "--goal",
     "correspondences": "--correspondences"}
)  # fmt: skip
def fly(
    out: Path = Opt(Path("flight"), "--out", "-o", help="Folder for flight.json and the rest."),
    scene: str = Opt("demo", help="Built-in scene, .toml scene file, frames folder or video."),
    camera: Path = camera_opt(),
    start: int = start_opt(),
    end: int = end_opt(),
    every: int = every_opt(),
    vision: str = Opt(None, help="render, points or oracle (default render; real: points)."),
    controller: str = Opt(
        "fuzzy", help="fuzzy (the paper's), fuzzy-plus, vfh (VFH+), potential or none."
    ),
    plot: bool = Opt(False, "--plot", help="Also trajectory.png (or .svg, .pdf): our Fig. 10."),
    figure_format: str = Opt("png", "--figure-format", help="png, svg or pdf."),
    rerun: Path = Opt(None, "--rerun", help="Save a rerun recording (.rrd)."),
    wind: str = Opt("none", help="Wind model: none, constant or gusts."),
    wind_speed: float = Opt(1.0, help="Mean wind along +x (constant) or gust σ, m/s."),
    seed: int = Opt(0, help="Seed of vision noise, odometry and gusts."),
    cruise_speed: float = Opt(1.5, help="Cruise speed along the optical axis, m/s."),
    camera_rate: float = Opt(10.0, help="Vision frames per second."),
    frames: str = Opt("0:1", help="Real scenes: the pair I:J to reconstruct."),
    baseline: float = Opt(None, help="Real scenes: metres between the pair (default: truth)."),
    goal_distance: float = Opt(20.0, help="Real scenes: goal this far ahead, m."),
    goal: str = Opt(None, help="Real scenes: goal x,y,z in the base frame, or frame:J."),
    start_frame: int = Opt(None, help="Real scenes: start at this camera of the sequence model."),
    timeout: float = Opt(90.0, help="Give up after this much simulated time, s."),
    correspondences: str = Opt(
        "klt", help="Render vision: klt (tracked keypoints) or sift (matched descriptors)."
    ),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """Fly a scene with vision in the loop: take off O → A, then avoid obstacles on A → D."""
    from quadavoid.sim.actions import FlyOptions
    from quadavoid.sim.actions import fly as action
    from quadavoid.sim.wind import Wind

    goal_frame, goal_xyz = term.parse_goal(goal, "--goal")
    options = FlyOptions(
        scene, out, vision, controller, Wind.from_kind(wind, wind_speed, seed), seed,
        cruise_speed, camera_rate, timeout, term.parse_pair(frames, "--frames"), baseline,
        goal_distance, goal_xyz, plot, rerun, force, start_frame=start_frame,
        goal_frame=goal_frame, correspondences=correspondences, camera=camera,
        video=video_frames(start, end, every), figure_format=figure_format,
    )  # fmt: skip
    with progress(json_out) as view:
        report = action(options, view)
    doc = report.to_dict()
    if json_out:
        print_json(doc)
    else:
        clear = "n/a" if doc["min_clearance_m"] is None else f"{doc['min_clearance_m']:.2f} m"
        console.print(
            Text(doc["status"], style="green" if report.success else "red")
            + f" in {doc['time_s']:.2f} s simulated, path {doc['path_length_m']:.2f} m "
            f"({doc['path_ratio']:.2f}× straight), min clearance {clear}, final error "
            f"{doc['final_error_m'] * 100:.1f} cm, vision {doc['vision_frames']} frames "
            f"({doc['vision_failures']} failed)"
        )
        stages = ", ".join(f"{k} {a:.1f}–{b:.1f} s" for k, (a, b) in doc["stages"].items())
        console.print(f"stages: {stages}")
        wrote(report.outputs)
    if not report.success:
        raise typer.Exit(code=1)


@app.command(
    epilog="Examples:\n\n  quadavoid campaign --scenes 200 --workers 2 --out runs/campaign\n\n"
    "  quadavoid campaign --scenes 5000 --cluster tcp://10.0.0.5:8786 --out runs/big\n\n"
    "  quadavoid campaign --scenes 5000 --cluster tcp://10.0.0.5:8786 --resume runs/big\n\n"
    "  quadavoid campaign --real rec/ --flights 30 --out runs/real",
)
@cli_errors()
def campaign(
    out: Path = Opt(None, "--out", "-o", help="Folder for flights.csv, summary.json, plot."),
    scenes: int = Opt(None, help="Number of random scenes [default: 20, resuming: as started]."),
    seed: int = Opt(None, help="Campaign seed: scene i depends on (seed, i) only [default: 0]."),
    vision: str = Opt(None, help="points, render or oracle [default: points]."),
    workers: int = Opt(1, help="Local worker processes."),
    cluster: str = Opt(None, help="Dask: local:K, or a scheduler address tcp://HOST:PORT."),
    resume: Path = Opt(None, help="Continue this interrupted campaign (same parameters)."),
    distribution: str = Opt(
        None,
        help="Scene distribution: default, dense, forest, walls or a .toml file "
        "[default: default].",
    ),
    controllers: str = Opt(
        None,
        help="Comma-separated controllers: fuzzy, fuzzy-plus, vfh, potential, none "
        "[default: fuzzy,none,potential].",
    ),
    real: Path = Opt(None, help="Real campaign in this sequence model (reconstruct output)."),
    flights: int = Opt(30, help="Real campaign: number of blocked missions."),
    figure_format: str = Opt("png", "--figure-format", help="png, svg or pdf."),
    keep_uncertain: bool = Opt(
        False, "--keep-uncertain", help="Render vision: use frames whose pose is uncertain."
    ),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """Fly random scenes with our controller and the baselines; compare them with intervals.

    Every scene blocks the straight line A → D; each is flown by every controller on the same
    scene, wind and noise. Results do not depend on --workers or --cluster. --resume takes
    the settings the campaign was started with; those given again must be the same.
    """
    from quadavoid.sim.actions import CampaignOptions, campaign_settings, can_resume
    from quadavoid.sim.actions import campaign as action

    if (out is None) == (resume is None):
        raise fail(
            "give --out (a new campaign) or --resume (an interrupted one)", json_out=json_out
        )
    folder = out or resume
    names = None if controllers is None else term.parse_names(controllers)
    s = campaign_settings(
        resume, scenes=scenes, seed=seed, vision=vision, distribution=distribution,
        controllers=names, drop_uncertain=False if keep_uncertain else None,
    )  # fmt: skip
    options = CampaignOptions(
        folder, s["scenes"], s["seed"], s["vision"], workers, cluster, s["distribution"],
        s["controllers"], resume is not None, force, real=real, flights=flights,
        figure_format=figure_format, drop_uncertain=s["drop_uncertain"],
    )  # fmt: skip
    try:
        with progress(json_out) as view:
            report = action(options, view)
    except (KeyboardInterrupt, Terminated) as exc:
        code = 130 if isinstance(exc, KeyboardInterrupt) else 143
        message = "interrupted; nothing was published"
        if real is None and can_resume(folder):
            message += f"; --resume {folder} flies the rest"
        raise fail(message, json_out=json_out, code=code) from None
    doc = report.to_dict()
    if json_out:
        return print_json(doc)

    def rate(s: dict[str, Any], key: str) -> str:
        lo, hi = s[f"{key}_rate_ci95"]
        return f"{s[f'{key}_rate']:.1%} [{lo:.1%}, {hi:.1%}]"

    rows = [
        [n, rate(s, "success"), rate(s, "collision"),
         f"{s['clearance_m_p5']:.2f} / {s['clearance_m_p50']:.2f}",
         fmt(s["path_ratio_median"], ".3f")]
        for n, s in doc["controllers"].items()
    ]  # fmt: skip
    columns = ["controller", "success [95 %]", "collision [95 %]", "clear p5/p50 m", "path"]
    seen = f"{doc['vision']} vision"
    title = f"{doc['scenes']} scenes, {seen}"
    if real is not None:
        title = f"{doc['scenes']} blocked missions in {real.name} (judge set), {seen}"
    term.show_table(console, title, columns, rows)
    for pair, tests in doc.get("paired", {}).items():
        console.print(
            f"{pair}: success p = {tests['success']['p_value']:.3g}, collision p = "
            f"{tests['collision']['p_value']:.3g} (exact McNemar on the same scenes)"
        )
    wrote(report.outputs)


@app.command(
    epilog="Examples:\n\n  quadavoid fuzzy --rules\n\n"
    "  quadavoid fuzzy --eval d=3.0,theta=20 --turn right --json\n\n"
    "  quadavoid fuzzy --plot --out figs/ --surface surface.csv --turn left",
)
@cli_errors({"rules": "--rules/--eval/--plot/--surface", "evaluate": "--eval", "plot_dir": "--out"})
def fuzzy(
    rules: bool = Opt(False, "--rules", help="Print the rule tables."),
    eval_spec: str = Opt(None, "--eval", help="Both engines at 'd=METRES,theta=DEGREES'."),
    turn: str = Opt("right", help="Turn of --eval and --surface: right or left."),
    plot: bool = Opt(False, "--plot", help="Write Fig. 5-8 and the control surfaces to --out."),
    out: Path = Opt(Path("figures"), "--out", "-o", help="Folder for the figures (--plot)."),
    figure_format: str = Opt("png", "--figure-format", help="png, svg or pdf."),
    surface: Path = Opt(None, help="Write the d × θ surface as a CSV grid."),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """The fuzzy avoidance controller (Table 2): rules, one evaluation, figures, surface grid.

    Heading change > 0 turns left (counter-clockwise seen from above), < 0 right.
    """
    from quadavoid.avoidance.actions import FuzzyOptions
    from quadavoid.avoidance.actions import fuzzy as action

    point = None
    if eval_spec is not None:
        values = term.parse_assignments(
            eval_spec, "--eval", ("d", "theta"), "d=METRES,theta=DEGREES"
        )
        point = (values["d"], values["theta"])
    plot_dir = out if plot else None
    report = action(FuzzyOptions(rules, point, turn, plot_dir, surface, force, figure_format))
    if json_out:
        return print_json(report.to_dict())
    for t, lines in (report.rules or {}).items():
        console.print(f"{t} turn")
        for line in lines:
            console.print("  " + line)
    if (e := report.evaluation) is not None:
        console.print(
            f"d {e['d_m']} m  θ {e['theta_deg']}°  {e['turn']} turn:  compiled "
            f"{e['compiled']['heading_change_deg']:+.4f}°  skfuzzy "
            f"{e['skfuzzy']['heading_change_deg']:+.4f}°  |diff| {e['abs_diff_deg']:.2e}°"
        )
    for path in report.written:
        console.print(f"wrote {path}")


@app.command(
    epilog="Examples:\n\n  quadavoid reconstruct ../shared/datasets/kitti_odometry_07_frames"
    "0000-0059 --out rec/\n\n  quadavoid reconstruct corridor/ --camera camera.yaml --frames 0:1"
    " --baseline 0.3 --attitude 0,0,45 --position 0,0,1.5 --out rec/\n\n"
    "  quadavoid reconstruct scene/ --frames all --step 5 --method paper --check pycolmap --json"
    "\n\nA scene of 3 frames or more is one model (--mode sequence); --out gets sparse/ (COLMAP),"
    " points.ply, trajectory.tum and sequence.json. --mode pairs (or --frames, --step): "
    "independent two-view models; --out gets reconstruction.json and per pair pairs/I_J/"
    "points.ply, points_base.ply (Eq. 6) and a COLMAP text model. Exit code 0 when a frame (or "
    "pair) succeeded, 1 when none did, 2 on bad input.",
)
@cli_errors(
    {"scene": "SCENE", "out_dir": "--out", "rerun_path": "--rerun", "baseline_m": "--baseline",
     "attitude_deg": "--attitude", "position_m": "--position", "max_error_px": "--max-error",
     "min_confidence": "--min-confidence", "pairs": "--frames", "all_pairs": "--frames"}
)  # fmt: skip
def reconstruct(
    scene: Path = Arg(..., help="A dataset folder, or images or a video (with --camera)."),
    camera: Path = camera_opt(),
    start: int = start_opt(),
    end: int = end_opt(),
    every: int = every_opt(),
    frames: str = Opt(None, help="Pairs: consecutive (default), all, or I:J[,I:J...]."),
    pairs: str = Opt(None, hidden=True),  # the old name of --frames, still read
    step: int = Opt(1, help="Use every K-th frame."),
    method: str = Opt("refined", help="paper (Eq. 1-4 only) or refined (+ LO, refinement)."),
    baseline: float = Opt(None, help="Distance between the camera centres, m (no truth)."),
    attitude: str = Opt(None, help="Body φ,θ,ψ at image 1, degrees (Eq. 6)."),
    position: str = Opt(None, help="Body x,y,z in the base frame at image 1, m (Eq. 6)."),
    max_error: float = Opt(1.0, help="RANSAC inlier threshold (Sampson distance), px."),
    seed: int = Opt(0, help="RANSAC random seed."),
    min_confidence: float = Opt(
        None, help="Poses below this confidence are 'uncertain' (default: the calibrated 0.5)."
    ),
    max_features: int = Opt(0, help="SIFT: keep the strongest N keypoints (0: all)."),
    contrast_threshold: float = Opt(0.04, help="SIFT contrast threshold (OpenCV's)."),
    first_octave: int = Opt(
        None,
        help="SIFT's first octave: -1 (upsampled) or 0 (~4× faster). Default: by frame size in"
        " the sequence mode (0 from 1000 px), -1 in the pairs mode.",
    ),
    check: str = Opt(None, help="'pycolmap': also run pycolmap and compare."),
    mode: str = Opt(
        "auto",
        help="sequence (one model, BA), pairs (two-view models), or auto: sequence"
        " for 3 frames or more unless --frames or --step choose pairs.",
    ),
    overlap: int = Opt(5, help="Sequence mode: match each frame with its next N."),
    refine_distortion: bool = Opt(
        None,
        "--refine-distortion/--fixed-distortion",
        help="Sequence mode: BA also refines the lens distortion as the map grows (not f, c)."
        " Default: when the camera has no distortion terms.",
        show_default=False,
    ),
    out: Path = Opt(None, "--out", "-o", help="Output folder."),
    rerun: Path = Opt(None, "--rerun", help="Save a rerun recording (.rrd)."),
    json_out: bool = json_opt(),
    force: bool = force_opt(),
) -> None:
    """One model of a sequence (tracks, PnP, N-view Eq. 4, bundle adjustment), or two-view
    models (SIFT, normalized 8-point + RANSAC, R and t, Eq. 4 points)."""
    from quadavoid.recon import FeatureOptions, TwoViewOptions
    from quadavoid.recon.actions import ReconstructOptions, ReconstructReport
    from quadavoid.recon.actions import reconstruct as action

    if frames is not None and pairs is not None:
        raise fail("give --frames only (--pairs is its old name)", json_out=json_out)
    flag, pairs = ("--frames", frames) if pairs is None else ("--pairs", pairs)
    if flag == "--pairs":
        sys.stderr.write("warning: --pairs is the old name of --frames and will go; use --frames\n")
    if mode == "auto" and pairs is not None:
        mode = "pairs"  # --frames, even "consecutive", asks for pairs
    pairs = pairs or "consecutive"
    chosen = None
    if pairs not in ("consecutive", "all"):
        chosen = tuple(term.parse_pair(p, flag) for p in pairs.split(","))
    options = ReconstructOptions(
        scene, camera, chosen, pairs == "all", step,
        TwoViewOptions(method=method, max_error_px=max_error, seed=seed,
                       **({} if min_confidence is None else {"min_confidence": min_confidence})),
        FeatureOptions(max_features=max_features, contrast_threshold=contrast_threshold,
                       first_octave=first_octave),
        baseline, term.parse_floats(attitude, "--attitude"),
        term.parse_floats(position, "--position"),
        check, settings.verbose, out, rerun, force, mode, overlap,
        video_frames(start, end, every), refine_distortion,
    )  # fmt: skip
    with progress(json_out) as view:
        report = action(options, view)
    if not isinstance(report, ReconstructReport):  # the sequence mode's model
        doc = report.to_dict()
        ate = doc.get("ate_rmse_m")
        if json_out:
            print_json(doc)
        else:
            console.print(
                f"{doc['registered']}/{doc['frames']} frames registered in "
                f"{len(doc['segments'])} segment(s), {doc['points']} points"
                + ("" if ate is None else f", ATE {fmt(ate, '.3f')} m")
            )
            wrote(doc["files"])
        if doc["registered"] == 0:
            first = doc["frame_status"][0] if doc["frame_status"] else {}
            why = first.get("reason") or "no initial pair"
            raise fail(f"no frame could be registered; frame {first.get('name', 0)}: {why}", code=1)
        return None
    if json_out:
        print_json(report.to_dict())
    else:
        rows = [
            [f"{p['i']}-{p['j']}",
             Text(p["status"], {"ok": "", "uncertain": "yellow"}.get(p["status"], "red")),
             p["num_matches"], p["num_inliers"], p["num_points"], fmt(p["reproj_rms_px"], ".3f"),
             fmt(p["confidence"], ".2f"), fmt(p["rot_sigma_deg"], ".3f"),
             fmt(p["rot_err_deg"], ".3f"), fmt(p["trans_dir_sigma_deg"], ".2f"),
             fmt(p["trans_dir_err_deg"], ".2f")]
            for p in report.pairs
        ]  # fmt: skip
        columns = ["pair", "status", "matches", "inliers", "points", "rms px", "conf", "rot σ°",
                   "rot°", "t dir σ°", "t dir°"]  # fmt: skip
        term.show_table(console, "pairs", columns, rows)
        s = report.summary
        line = (
            f"{s['pairs_ok']} pairs ok, {s['pairs_uncertain']} uncertain, "
            f"{s['pairs_failed']} failed"
        )
        if s["rot_err_deg"]["median"] is not None:
            line += f"; rotation error median {s['rot_err_deg']['median']:.3f}°"
            line += f", translation direction {s['trans_dir_err_deg']['median']:.2f}°"
        console.print(line)
        wrote({k: v for k, v in (("folder", out), ("recording", report.rerun)) if v is not None})
    if report.pairs_ok == 0:
        raise fail(f"no pair could be reconstructed: {'; '.join(report.failure_reasons)}", code=1)


@app.command(
    epilog="Examples:\n\n  quadavoid view rec/pair.rrd\n\n"
    "  quadavoid view demo_flight/flight.rrd --web --port 9090 --open\n\n"
    "--web serves rerun's web viewer on --bind (127.0.0.1 unless asked) and prints the address "
    "that opens the recording. Ctrl-C stops it.",
)
@cli_errors({"recording": "RECORDING"})
def view(
    recording: Path = Arg(..., help="A .rrd from --rerun.", show_default=False),
    web: bool = Opt(False, "--web", help="Serve the web viewer instead of opening a window."),
    bind: str = Opt("127.0.0.1", help="Address the web viewer listens on."),
    port: int = Opt(9090, help="HTTP port of the web viewer."),
    grpc_port: int = Opt(9876, help="Port of rerun's data server the web viewer reads."),
    open_browser: bool = Opt(False, "--open", help="Open the address in a browser."),
) -> None:
    """Open a recording (images, keypoints, cameras, clouds, flights) in rerun's viewer."""
    from quadavoid import viewer

    options = viewer.ViewOptions(recording, web, bind, port, grpc_port)
    argv = viewer.prepare(options)
    if web:
        url = viewer.recording_url(options)
        sys.stderr.write(f"serving the recording at {url} (Ctrl-C stops it)\n")
        sys.stderr.flush()
        if open_browser:
            import webbrowser

            webbrowser.open(url)
    code = viewer.run_viewer(argv)
    if code not in (0, 130, 143):
        raise fail(f"the rerun viewer exited with code {code}", code=code)
    if code:
        raise typer.Exit(code=code)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: usage errors are one line and exit 2 too."""
    from quadavoid.terminal import silence_native_stderr

    args = sys.argv[1:] if argv is None else argv
    # Decided before parsing: a command's imports may already load chatty native libraries.
    if not any(a in ("-v", "--verbose") for a in args):
        silence_native_stderr()
    signal.signal(signal.SIGTERM, term.on_sigterm)
    click_exception = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")
    try:
        code = typer.main.get_command(app).main(args, "quadavoid", standalone_mode=False)
    except click_exception as exc:
        ctx = getattr(exc, "ctx", None)
        hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        sys.stderr.write(f"error: {term.one_line(exc.format_message())}{hint}\n")
        sys.exit(getattr(exc, "exit_code", 2) or 2)
    except (KeyboardInterrupt, typer.Abort):
        sys.stderr.write("error: interrupted\n")
        sys.exit(130)
    except Terminated:
        sys.stderr.write("error: terminated\n")
        sys.exit(143)
    finally:
        term.exit_at_once_on_signal()  # the command's cleanup is done; shutdown is not
        term.skip_final_collection()
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
