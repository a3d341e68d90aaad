"""The ``quadavoid`` command line: map flags to options, call one action, render its report.

Every command follows the same contract (OpenSfM's commands are the model; the actions live in
the packages: ``calib.actions``, ``recon.actions``, ``sim.actions``, ``avoidance.actions``,
``datasets.actions``):

* ``-h/--help`` with examples; ``--json`` prints exactly one JSON object on stdout (on failure
  ``{"error": "..."}``) and nothing else;
* human output on stdout, progress on stderr (a bar on a terminal, plain lines otherwise);
* one error boundary (:func:`cli_errors`): bad input of any kind — our errors, unreadable or
  unwritable paths, options out of range, files OpenCV or a parser cannot read — is one plain
  line on stderr and exit code 2; Ctrl-C and SIGTERM exit 130 and 143 and leave nothing behind;
  anything else is one line saying it is a bug (the traceback with ``--debug`` or
  ``QUADAVOID_DEBUG=1``);
* libraries' own chatter (libpng, libjpeg, OpenCV, pycolmap, pooch, warnings) stays off the
  user's stderr unless ``-v/--verbose``;
* outputs are published all at once and never replace an existing output without ``--force``.

Heavy libraries are imported inside the commands so that ``quadavoid --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import functools
import json
import logging
import os
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console

from quadavoid import __version__
from quadavoid.errors import OptionsError, OutputExistsError, QuadavoidError

app = typer.Typer(
    name="quadavoid",
    help="Monocular see-and-avoid for quadcopters: calibrate a camera, reconstruct obstacles, "
    "fly the fuzzy avoidance controller in simulation.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
)

console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)

F = TypeVar("F", bound=Callable[..., Any])


@dataclass
class _Settings:
    """The global flags (``quadavoid -v fly …``), read by the boundary and the progress."""

    verbose: bool = False
    quiet: bool = False
    debug: bool = False


settings = _Settings()


def _show_version(value: bool) -> None:
    if value:
        sys.stdout.write(f"quadavoid {__version__}\n")
        raise typer.Exit()


@app.callback()
def _root(
    verbose: Annotated[
        bool, typer.Option("--verbose", "-v", help="Show the libraries' own log lines.")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress on stderr.")] = False,
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the traceback of an internal error.")
    ] = False,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_show_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Monocular see-and-avoid for quadcopters."""
    settings.verbose = verbose
    settings.quiet = quiet
    settings.debug = debug or os.environ.get("QUADAVOID_DEBUG", "") not in ("", "0")


JsonOpt = Annotated[
    bool, typer.Option("--json", help="Print one JSON object on stdout, nothing else.")
]
ForceOpt = Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")]


# ---------------------------------------------------------------------------------------------
# the error boundary
# ---------------------------------------------------------------------------------------------


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that staged outputs are cleaned up on the way out."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated()


def _one_line(text: Any) -> str:
    return " ".join(str(text).split())


def flag_name(field: str, flags: dict[str, str]) -> str:
    """The flag an options field came from: the command's map, else ``--field-name``."""
    return flags.get(field, "--" + field.replace("_", "-"))


def _is_cv2_error(exc: BaseException) -> bool:
    return type(exc).__module__.startswith("cv2") and type(exc).__name__ == "error"


def describe_error(exc: BaseException, flags: dict[str, str]) -> str | None:
    """The one-line message of an expected failure, or None for a bug."""
    import tomllib

    if isinstance(exc, OptionsError):
        return f"{flag_name(exc.field, flags)} {_one_line(exc.detail)}"
    if isinstance(exc, OutputExistsError):
        return f"{_one_line(exc)}; pass --force to overwrite it"
    if isinstance(exc, QuadavoidError):
        return _one_line(exc)
    if isinstance(exc, OSError):
        where = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
        what = exc.strerror or _one_line(exc)
        return f"{what}: {where}" if where else what
    if _is_cv2_error(exc):
        detail = getattr(exc, "err", None) or _one_line(exc)
        return f"OpenCV cannot use the input: {_one_line(detail)}"
    if isinstance(exc, tomllib.TOMLDecodeError):
        return f"invalid TOML: {_one_line(exc)}"
    if isinstance(exc, json.JSONDecodeError):
        return f"invalid JSON: {_one_line(exc)}"
    if isinstance(exc, UnicodeDecodeError):
        return f"not a text file ({exc.encoding} cannot decode it)"
    return None


def _write_error(line: str, json_out: bool) -> None:
    if json_out:
        print_json({"error": line})
    sys.stderr.write(f"error: {line}\n")
    sys.stderr.flush()


@contextlib.contextmanager
def quiet_libraries() -> Iterator[None]:
    """Keep Python-level chatter (warnings, pooch's and numba's loggers) off stderr unless
    --verbose. Native libraries are silenced at the file-descriptor level by :func:`main`."""
    if settings.verbose:
        yield
        return
    loggers = [logging.getLogger(name) for name in ("pooch", "numba", "matplotlib", "PIL")]
    levels = [lg.level for lg in loggers]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for lg in loggers:
            lg.setLevel(logging.ERROR)
        try:
            yield
        finally:
            for lg, level in zip(loggers, levels, strict=True):
                lg.setLevel(level)


def cli_errors(fn: F | None = None, *, flags: dict[str, str] | None = None) -> Any:
    """The error boundary of one command (see the module doc); ``flags`` maps options fields
    to the command's flags where the name differs (``{"noise_sigma": "--noise"}``)."""
    flag_map = flags or {}

    def decorate(fn: F) -> F:
        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            json_out = bool(kwargs.get("json_out", False))
            with contextlib.suppress(ValueError):  # not the main thread: leave SIGTERM alone
                signal.signal(signal.SIGTERM, _on_sigterm)
            try:
                with quiet_libraries():
                    return fn(*args, **kwargs)
            except typer.Exit:
                raise
            except KeyboardInterrupt:
                _write_error("interrupted; nothing was written", json_out)
                raise typer.Exit(code=130) from None
            except Terminated:
                _write_error("terminated; nothing was written", json_out)
                raise typer.Exit(code=143) from None
            except Exception as exc:
                line = describe_error(exc, flag_map)
                if line is not None:
                    _write_error(line, json_out)
                    raise typer.Exit(code=2) from None
                if settings.debug:
                    traceback.print_exc(file=sys.stderr)
                _write_error(
                    f"internal error, a bug in quadavoid ({type(exc).__name__}: "
                    f"{_one_line(exc)}); run with --debug for the traceback",
                    json_out,
                )
                raise typer.Exit(code=1) from None

        return wrapper  # type: ignore[return-value]

    return decorate(fn) if fn is not None else decorate


def fail(message: str, *, json_out: bool = False, code: int = 2) -> typer.Exit:
    """Write one error line and return the Exit to raise (``raise fail(...)``)."""
    _write_error(message, json_out)
    return typer.Exit(code=code)


def print_json(obj: Any) -> None:
    """Write ``obj`` as one JSON document on stdout."""
    sys.stdout.write(json.dumps(obj, indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


# ---------------------------------------------------------------------------------------------
# parsers: one per notation, used by every command
# ---------------------------------------------------------------------------------------------


def parse_pair(text: str, flag: str) -> tuple[int, int]:
    """``"I:J"`` → (I, J): two frame indices, I < J."""
    left, sep, right = text.partition(":")
    try:
        if not sep:
            raise ValueError
        i, j = int(left), int(right)
    except ValueError:
        raise fail(f"{flag} expects I:J (two frame indices), got {text!r}") from None
    if i < 0 or j <= i:
        raise fail(f"{flag} needs 0 <= I < J, got {text!r}")
    return i, j


def parse_floats(text: str | None, flag: str, n: int = 3) -> tuple[float, ...] | None:
    """``"x,y,z"`` → n finite floats (None stays None)."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != n or not all(v == v and abs(v) != float("inf") for v in values):
        raise fail(f"{flag} expects {n} finite numbers separated by commas, got {text!r}")
    return values


def parse_assignments(text: str, flag: str, keys: tuple[str, ...]) -> dict[str, float]:
    """``"d=3,theta=20"`` → {"d": 3.0, "theta": 20.0}: every key once, nothing else."""
    values: dict[str, float] = {}
    for part in text.split(","):
        key, sep, raw = part.partition("=")
        key = key.strip()
        if not sep or key not in keys:
            raise fail(f"{flag} expects {','.join(k + '=NUMBER' for k in keys)}, got {text!r}")
        if key in values:
            raise fail(f"{flag} gives {key} twice: {text!r}")
        try:
            values[key] = float(raw)
        except ValueError:
            raise fail(f"{flag}: {key}={raw.strip()!r} is not a number") from None
    if set(values) != set(keys):
        raise fail(f"{flag} needs {' and '.join(keys)}, got {text!r}")
    return values


# ---------------------------------------------------------------------------------------------
# progress: a bar on a terminal, plain periodic lines otherwise
# ---------------------------------------------------------------------------------------------


class ProgressView:
    """The ``progress(stage, done, total)`` callback the actions take, drawn on stderr."""

    PLAIN_PERIOD_S = 15.0

    def __init__(self, enabled: bool):
        self.enabled = enabled and not settings.quiet
        self.rich = None
        self.tasks: dict[str, Any] = {}
        self.started = time.monotonic()
        self.last_line = -float("inf")

    def __enter__(self) -> ProgressView:
        if self.enabled and err_console.is_terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.rich = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("eta"),
                TimeRemainingColumn(),
                console=err_console,
                transient=True,
            )
            self.rich.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.rich is not None:
            self.rich.__exit__(*exc)

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.rich is not None:
            if stage not in self.tasks:
                self.tasks[stage] = self.rich.add_task(stage, total=total)
            self.rich.update(self.tasks[stage], completed=done, total=total)
            return
        now = time.monotonic()
        elapsed = now - self.started
        # Silent for short work (a quick failure stays one line), then a line every period.
        if elapsed < self.PLAIN_PERIOD_S or now - self.last_line < self.PLAIN_PERIOD_S:
            return
        self.last_line = now
        eta = "" if done == 0 else f", eta {elapsed * (total - done) / done:.0f} s"
        sys.stderr.write(f"{stage}: {done}/{total} ({elapsed:.0f} s{eta})\n")
        sys.stderr.flush()

    def step_callback(self, stage: str, total: int) -> Callable[..., None]:
        """A callback counting calls (``on_frame=view.step_callback("frames", n)``)."""
        count = [0]

        def step(*_: Any) -> None:
            count[0] += 1
            self(stage, count[0], total)

        return step


@contextlib.contextmanager
def progress_bar(description: str, total: int, *, enabled: bool = True) -> Iterator[Any]:
    with ProgressView(enabled) as view:
        yield view.step_callback(description, total)


def progress_view(json_out: bool) -> ProgressView:
    return ProgressView(enabled=not json_out)


# ---------------------------------------------------------------------------------------------
# calibrate
# ---------------------------------------------------------------------------------------------


@app.command(
    epilog="Examples:\n\n"
    "  quadavoid calibrate photos/ --board 9x6 --square 0.025 --out camera.yaml\n\n"
    "  quadavoid calibrate 'photos/left*.jpg' --fix-aspect --max-view-error 1.0 --json\n\n"
    "  quadavoid calibrate --demo --out demo_camera.yaml   (built-in synthetic views)",
)
@cli_errors
def calibrate(
    images: Annotated[
        list[str] | None,
        typer.Argument(
            help="Image files, folders of images, or glob patterns.", show_default=False
        ),
    ] = None,
    board: Annotated[str, typer.Option(help="Inner corners as COLSxROWS.")] = "9x6",
    square: Annotated[
        float, typer.Option(help="Square side in metres (sets the extrinsics' unit).")
    ] = 0.025,
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Camera model to write (OpenCV YAML).")
    ] = Path("camera.yaml"),
    fix_aspect: Annotated[bool, typer.Option("--fix-aspect", help="Force fx = fy.")] = False,
    max_view_error: Annotated[
        float | None,
        typer.Option(
            help="Drop views whose RMS reprojection error exceeds this (px) and recalibrate."
        ),
    ] = None,
    demo: Annotated[
        bool,
        typer.Option("--demo", help="Calibrate the built-in synthetic views (known ground truth)."),
    ] = False,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Calibrate a camera from chessboard photos (OpenCV's model: K and k1 k2 p1 p2 k3)."""
    from quadavoid import calib
    from quadavoid.fileio import check_writable

    check_writable(out, force=force)  # fail before the long work, not after it
    options = calib.CalibrationOptions(
        board=calib.Board.parse(board, square),
        fix_aspect=fix_aspect,
        max_view_error_px=max_view_error,
    )
    truth = None
    if demo:
        if images:
            raise calib.CalibrationError("give either IMAGES or --demo, not both")
        synthetic = calib.synthetic_views(options.board)
        views, truth = synthetic.views, synthetic.camera
    else:
        paths = calib.expand_image_paths(images or [])
        with progress_bar("reading images", len(paths), enabled=not json_out) as step:
            views = calib.read_views(paths, on_view=lambda _: step())
    with progress_bar("finding corners", len(views), enabled=not json_out) as step:
        result = calib.calibrate_camera(views, options, on_view=lambda _: step())
    calib.save_calibration(out, result, force=force)

    report = result.summary()
    report["out"] = str(out)
    if truth is not None:
        report["ground_truth"] = {
            "camera_matrix": truth.K.tolist(),
            "dist_coeffs": truth.dist.tolist(),
        }
    if json_out:
        print_json(report)
        return
    _print_calibration(result, out, truth)


def _print_calibration(result: Any, out: Path, truth: Any) -> None:
    from rich.table import Table

    table = Table(title="views", show_lines=False)
    table.add_column("view")
    table.add_column("used")
    table.add_column("RMS px", justify="right")
    table.add_column("note")
    for v in result.views:
        err = "" if v.rms_px is None else f"{v.rms_px:.3f}"
        table.add_row(v.name, "yes" if v.used else "[red]no[/red]", err, v.note)
    console.print(table)
    cam = result.camera
    console.print(
        f"RMS {result.rms_px:.3f} px over {result.views_used} views  "
        f"fx {cam.fx:.2f}  fy {cam.fy:.2f}  cx {cam.cx:.2f}  cy {cam.cy:.2f}  "
        f"dist {' '.join(f'{d:+.4f}' for d in cam.dist)}"
    )
    if truth is not None:
        console.print(
            f"ground truth      fx {truth.fx:.2f}  fy {truth.fy:.2f}  cx {truth.cx:.2f}  "
            f"cy {truth.cy:.2f}  dist {' '.join(f'{d:+.4f}' for d in truth.dist)}"
        )
    console.print(f"wrote {out}")


# ---------------------------------------------------------------------------------------------
# dataset
# ---------------------------------------------------------------------------------------------

dataset_app = typer.Typer(
    help="Scenes: list and fetch public datasets, import, render synthetic ones, inspect, verify.",
    no_args_is_help=True,
)
app.add_typer(dataset_app, name="dataset")

FormatOpt = Annotated[
    str | None,
    typer.Option(
        "--format", help="Force a reader: quadavoid, kitti, middlebury, vgg, euroc, folder."
    ),
]
CameraOpt = Annotated[
    Path | None, typer.Option("--camera", help="Camera YAML replacing the dataset's calibration.")
]


@dataset_app.command(
    "list", epilog="Examples:\n\n  quadavoid dataset list\n\n  quadavoid dataset list --json"
)
@cli_errors
def dataset_list(json_out: JsonOpt = False) -> None:
    """Show the known public datasets and the built-in synthetic scenes."""
    from quadavoid import datasets

    entries = [e.to_dict() for e in datasets.REGISTRY.values()]
    if json_out:
        print_json({"datasets": entries, "synthetic_scenes": datasets.builtin_scenes()})
        return
    from rich.table import Table

    table = Table(title="public datasets")
    for col in ("name", "size", "license", "checksums"):
        table.add_column(col, overflow="fold")
    for e in entries:
        checks = "recorded" if e["checksums_recorded"] else "[yellow]not recorded[/yellow]"
        table.add_row(e["name"], e["size"], e["license"], checks)
    console.print(table)
    for e in entries:
        console.print(f"[bold]{e['name']}[/bold]: {e['title']} — {e['origin']}", highlight=False)
    console.print("built-in synthetic scenes: " + ", ".join(datasets.builtin_scenes()))


@dataset_app.command(
    "fetch",
    epilog="Examples:\n\n  quadavoid dataset fetch middlebury-templering --data-dir ~/data\n\n"
    "  quadavoid dataset fetch kitti-odometry --data-dir ~/data --mirror http://mirror.local/kitti",
)
@cli_errors
def dataset_fetch(
    name: Annotated[str, typer.Argument(help="Registry name (see 'quadavoid dataset list').")],
    data_dir: Annotated[
        Path, typer.Option("--data-dir", envvar="QUADAVOID_DATA", help="Where datasets live.")
    ],
    mirror: Annotated[
        str | None, typer.Option(help="Base URL serving the same archives (same checksums).")
    ] = None,
    allow_unverified: Annotated[
        bool,
        typer.Option(
            "--allow-unverified", help="Download archives whose checksum is not recorded."
        ),
    ] = False,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Download a public dataset with pooch, verify its checksums and unpack it atomically."""
    from quadavoid import datasets

    entry = datasets.get_entry(name)
    if mirror:
        entry = datasets.with_mirror(entry, mirror)
    report = datasets.fetch(
        entry, data_dir, allow_unverified=allow_unverified, force=force, progressbar=not json_out
    )
    if json_out:
        print_json(report)
        return
    for a in report["archives"]:
        state = "verified" if a["verified"] else "[yellow]unverified[/yellow]"
        console.print(f"{a['url']}  sha256 {a['sha256']}  {state}")
    console.print(f"unpacked into {report['path']} (format {report['format']})")


@dataset_app.command(
    "import",
    epilog="Examples:\n\n"
    "  quadavoid dataset import ../shared/datasets/middlebury_templeRing --out temple\n\n"
    "  quadavoid dataset import photos/ --camera camera.yaml --out corridor",
)
@cli_errors
def dataset_import(
    source: Annotated[Path, typer.Argument(help="A dataset folder in any known layout.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder to write the normalized scene.")],
    format: FormatOpt = None,
    camera: CameraOpt = None,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Convert a dataset into the normalized layout (scene.json, camera.yaml, images/)."""
    from quadavoid import datasets
    from quadavoid.fileio import check_writable

    check_writable(out, force=force)
    scene = datasets.load_scene(source, format, camera)
    with progress_bar("importing frames", len(scene), enabled=not json_out) as step:
        datasets.import_scene(scene, out, force=force, on_frame=lambda _: step())
    summary = datasets.load_scene(out).summary()
    if json_out:
        print_json(summary)
        return
    console.print(f"wrote {out}: {summary['frames']} frames from {scene.format} ({source})")


@dataset_app.command(
    "synth",
    epilog="Examples:\n\n  quadavoid dataset synth --scene demo --out demo_scene\n\n"
    "  quadavoid dataset synth --scene my_world.toml --frames 80 --noise 0 --out clean",
)
@cli_errors
def dataset_synth(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder to write the scene.")],
    scene: Annotated[str, typer.Option(help="Built-in scene name or a .toml scene file.")] = "demo",
    frames: Annotated[
        int | None, typer.Option(help="Frames along the path (default: the file's).")
    ] = None,
    noise: Annotated[float, typer.Option(help="Pixel noise sigma, grey levels.")] = 1.5,
    blur: Annotated[float, typer.Option(help="Gaussian blur sigma, pixels.")] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the pixel noise.")] = 0,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Render a synthetic sequence with exact poses and per-pixel true depth."""
    from quadavoid import datasets
    from quadavoid.fileio import check_writable

    check_writable(out, force=force)
    world = datasets.load_world(scene)
    n = world.path.frames if frames is None else frames
    if n < 2:
        raise datasets.DatasetError("--frames must be at least 2")
    options = datasets.RenderOptions(noise_sigma=noise, blur_sigma=blur)
    with progress_bar(f"rendering {world.name}", n, enabled=not json_out) as step:
        datasets.synthesize(
            world, out, frames=n, options=options, seed=seed, force=force, on_frame=lambda _: step()
        )
    summary = datasets.load_scene(out).summary()
    if json_out:
        print_json(summary)
        return
    console.print(f"wrote {out}: {n} frames of {world.name} ({world.description})")


@dataset_app.command(
    "info",
    epilog="Examples:\n\n"
    "  quadavoid dataset info ../shared/datasets/kitti_odometry_07_frames0000-0059\n\n"
    "  quadavoid dataset info demo_scene --json",
)
@cli_errors
def dataset_info(
    path: Annotated[Path, typer.Argument(help="A scene folder.")],
    format: FormatOpt = None,
    camera: CameraOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Print what a scene holds: frames, camera, poses, timestamps, IMU, points."""
    from quadavoid import datasets

    summary = datasets.load_scene(path, format, camera).summary()
    if json_out:
        print_json(summary)
        return
    from rich.table import Table

    table = Table(title=str(path), show_header=False)
    for key, value in summary.items():
        table.add_row(key, json.dumps(value) if isinstance(value, dict | list) else str(value))
    console.print(table)


@dataset_app.command(
    "verify",
    epilog="Examples:\n\n  quadavoid dataset verify demo_scene\n\n"
    "  quadavoid dataset verify temple --json",
)
@cli_errors
def dataset_verify(
    path: Annotated[Path, typer.Argument(help="A scene folder.")],
    format: FormatOpt = None,
    camera: CameraOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """Check every frame decodes at the camera's size, poses are finite, checksums match."""
    from quadavoid import datasets

    report = datasets.verify_scene(path, format, camera)
    if json_out:
        print_json(report)
    else:
        for problem in report["problems"]:
            err_console.print(f"[red]problem:[/red] {problem}", highlight=False, soft_wrap=True)
        state = "[green]ok[/green]" if report["ok"] else "[red]FAILED[/red]"
        console.print(
            f"{state}: {report['frames']} frames ({report['format']}), "
            f"{report['checksums_checked']} checksums checked, {len(report['problems'])} problems"
        )
    if not report["ok"]:
        raise typer.Exit(code=2)  # the scene is bad input for every later stage


# ---------------------------------------------------------------------------------------------
# fly
# ---------------------------------------------------------------------------------------------


@app.command(
    epilog="Examples:\n\n"
    "  quadavoid fly --scene demo --out runs/demo --plot\n\n"
    "  quadavoid fly --scene demo --vision points --controller potential --out runs/pf --json\n\n"
    "  quadavoid fly --scene my_world.toml --wind gusts --wind-speed 2 --seed 3 --out runs/w\n\n"
    "  quadavoid fly --scene demo --out runs/demo --rerun runs/demo/flight.rrd --force",
)
@cli_errors
def fly(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for flight.json and trajectory.csv.")
    ] = Path("flight"),
    scene: Annotated[
        str, typer.Option(help="Built-in scene (demo, empty, poles) or a .toml scene file.")
    ] = "demo",
    vision: Annotated[
        str | None,
        typer.Option(
            help="render (images → recon), points (projected keypoints) or oracle; default "
            "render for synthetic scenes, points for real ones.",
            show_default=False,
        ),
    ] = None,
    controller: Annotated[
        str, typer.Option(help="fuzzy (the paper's), none (straight), potential (baseline).")
    ] = "fuzzy",
    plot: Annotated[
        bool, typer.Option("--plot", help="Write trajectory.png: our Fig. 10 (3-D + top view).")
    ] = False,
    rerun: Annotated[
        Path | None,
        typer.Option("--rerun", help="Save a rerun recording (.rrd): images, points, zone, path."),
    ] = None,
    wind: Annotated[str, typer.Option(help="Wind model: none, constant or gusts.")] = "none",
    wind_speed: Annotated[
        float, typer.Option(help="Mean wind speed along +x (constant) or gust σ (gusts), m/s.")
    ] = 1.0,
    seed: Annotated[int, typer.Option(help="Seed of vision noise, odometry and gusts.")] = 0,
    cruise_speed: Annotated[
        float, typer.Option(help="Cruise speed along the camera's optical axis, m/s.")
    ] = 1.5,
    camera_rate: Annotated[float, typer.Option(help="Vision frames per second.")] = 10.0,
    frames: Annotated[
        str, typer.Option(help="Real scenes: the pair I:J to reconstruct the obstacles from.")
    ] = "0:1",
    baseline: Annotated[
        float | None,
        typer.Option(
            help="Real scenes: metres between the pair's cameras (default: ground truth)."
        ),
    ] = None,
    goal_distance: Annotated[
        float, typer.Option(help="Real scenes: goal this far ahead along the optical axis, m.")
    ] = 20.0,
    goal: Annotated[
        str | None, typer.Option(help="Real scenes: goal x,y,z in the base frame (A = 0,0,3).")
    ] = None,
    timeout: Annotated[
        float, typer.Option(help="Give up after this much simulated time, s.")
    ] = 90.0,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Fly a scene with vision in the loop: take off O → A, then avoid obstacles on A → D.

    --scene is a built-in or .toml synthetic scene, or a folder of real frames that
    'quadavoid dataset' reads: then frames I:J are reconstructed and flown through with points
    vision (the default there), the vehicle starting where camera I was.

    The camera (mounted as Eq. 6 says) feeds the reconstruction, the obstacle zone feeds the
    fuzzy controller (Table 2), its heading drives the PID-controlled quadcopter (Eq. 7-10).
    Exit code 0 when the goal was reached without collision, 1 otherwise (flight.json says
    why), 2 on bad input.
    """
    from quadavoid import datasets, sim
    from quadavoid.sim.loop import LoopOptions, fly_world
    from quadavoid.sim.loop_output import write_loop_flight
    from quadavoid.sim.output import check_outputs

    if vision is None:
        vision = "points" if Path(scene).is_dir() else "render"
    options = LoopOptions(
        vision=vision,
        controller=controller,
        camera_rate_hz=camera_rate,
        cruise_speed=cruise_speed,
        timeout_s=timeout,
        seed=seed,
    )
    check_outputs(out, plot=plot, rerun_path=rerun, force=force)  # fail before flying
    if Path(scene).is_dir():
        from quadavoid.sim.real import real_world

        goal_xyz = None
        if goal is not None:
            try:
                goal_xyz = tuple(float(v) for v in goal.split(","))
            except ValueError:
                raise sim.SimulationError(f"--goal must be x,y,z, got {goal!r}") from None
        world = real_world(
            scene, frames, baseline=baseline, goal_distance=goal_distance, goal=goal_xyz
        )
    else:
        world = datasets.load_world(scene)
    with (
        console.status(f"flying {world.name} with {vision} vision", spinner="dots")
        if (not json_out)
        else contextlib.nullcontext()
    ):
        flight = fly_world(
            world, options, wind=sim.Wind.from_cli(wind, wind_speed, seed), keep_frames=bool(rerun)
        )
    written = write_loop_flight(flight, out, plot=plot, rerun_path=rerun, force=force)
    report = flight.summary()
    report["outputs"] = written
    if json_out:
        print_json(report)
    else:
        _print_flight(report, written)
    if not report["success"]:
        raise typer.Exit(code=1)


@app.command(
    epilog="Examples:\n\n"
    "  quadavoid campaign --scenes 200 --vision points --workers 2 --out runs/campaign\n\n"
    "  quadavoid campaign --scenes 30 --vision render --workers 2 --out runs/render --json\n\n"
    "  quadavoid campaign --scenes 50 --distribution my_dist.toml --seed 7 --out runs/mine",
)
@cli_errors
def campaign(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for flights.csv, summary.json.")],
    scenes: Annotated[int, typer.Option(help="Number of random scenes.")] = 20,
    seed: Annotated[
        int, typer.Option(help="Campaign seed: scene i depends on (seed, i) only.")
    ] = 0,
    vision: Annotated[str, typer.Option(help="points, render or oracle.")] = "points",
    workers: Annotated[int, typer.Option(help="Local worker processes.")] = 1,
    distribution: Annotated[
        str, typer.Option(help="Scene distribution: 'default' or a .toml file (see its comments).")
    ] = "default",
    controllers: Annotated[
        str, typer.Option(help="Comma-separated controllers to fly on every scene.")
    ] = "fuzzy,none,potential",
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Fly random scenes with our controller and the baselines; compare them.

    Every scene blocks the straight line A → D with at least one obstacle; each is flown by
    every controller on the same scene, wind and noise. Results do not depend on --workers.
    """
    from quadavoid.sim.campaign import check_campaign_outputs, run_campaign, write_campaign

    check_campaign_outputs(out, force=force)
    names = tuple(c.strip() for c in controllers.split(",") if c.strip())
    with progress_bar("flying", scenes * len(names), enabled=not json_out) as step:
        result = run_campaign(
            scenes,
            seed=seed,
            vision=vision,
            workers=workers,
            controllers=names,
            distribution=distribution,
            on_flight=lambda _: step(),
        )
    written = write_campaign(result, out, force=force)
    summary = dict(result.summary, outputs=written)
    if json_out:
        print_json(summary)
        return
    from rich.table import Table

    table = Table(title=f"{scenes} scenes, {vision} vision")
    for col in (
        "controller",
        "success",
        "collision",
        "clearance p5 / p50 m",
        "path ratio",
        "time s",
    ):
        table.add_column(col, justify="right")
    for name, s in summary["controllers"].items():
        ratio = "-" if s["path_ratio_median"] is None else f"{s['path_ratio_median']:.3f}"
        time_s = "-" if s["time_s_median"] is None else f"{s['time_s_median']:.1f}"
        table.add_row(
            name,
            f"{s['success_rate']:.1%}",
            f"{s['collision_rate']:.1%}",
            f"{s['clearance_m_p5']:.2f} / {s['clearance_m_p50']:.2f}",
            ratio,
            time_s,
        )
    console.print(table)
    if "straight_line_collision_rate" in summary:
        rate = summary["straight_line_collision_rate"]
        console.print(
            f"straight line (no avoidance) collides in {rate:.0%} of the scenes; "
            f"wall {summary['wall_s']:.1f} s"
        )
    for kind, path in written.items():
        console.print(f"wrote {kind}: {path}")


def _print_flight(report: dict[str, Any], written: dict[str, str]) -> None:
    colour = "green" if report["success"] else "red"
    clear = report["min_clearance_m"]
    clear_text = "n/a" if clear is None else f"{clear:.2f} m"
    console.print(
        f"[{colour}]{report['status']}[/{colour}] in {report['time_s']:.2f} s simulated, "
        f"path {report['path_length_m']:.2f} m ({report['path_ratio']:.2f}× straight), "
        f"min clearance {clear_text}, "
        f"final error {report['final_error_m'] * 100:.1f} cm, "
        f"vision {report['vision_frames']} frames ({report['vision_failures']} failed)"
    )
    stages = ", ".join(f"{k} {v[0]:.1f}–{v[1]:.1f} s" for k, v in report["stages"].items())
    console.print(f"stages: {stages}")
    for kind, path in written.items():
        console.print(f"wrote {kind}: {path}")


# ---------------------------------------------------------------------------------------------
# fuzzy: the controller of section 4 (Table 2)
# ---------------------------------------------------------------------------------------------


def _parse_fuzzy_eval(spec: str) -> tuple[float, float]:
    """``"d=3.0,theta=20"`` → (3.0, 20.0); unknown or missing keys are an error."""
    from quadavoid.errors import InputError

    values: dict[str, float] = {}
    for part in spec.split(","):
        key, sep, raw = part.partition("=")
        key = key.strip()
        if not sep or key not in ("d", "theta"):
            raise InputError(f"--eval expects 'd=METRES,theta=DEGREES', got {spec!r}")
        try:
            values[key] = float(raw)
        except ValueError:
            raise InputError(f"--eval: {key}={raw!r} is not a number") from None
    if set(values) != {"d", "theta"}:
        raise InputError(f"--eval needs both d and theta, got {spec!r}")
    return values["d"], values["theta"]


@app.command(
    epilog="Examples:\n\n"
    "  quadavoid fuzzy --rules   (Table 2 and its mirror, IF … THEN …)\n\n"
    "  quadavoid fuzzy --eval d=3.0,theta=20 --turn right --json\n\n"
    "  quadavoid fuzzy --plot figs/   (Fig. 5–8 and the control surfaces)\n\n"
    "  quadavoid fuzzy --surface surface.csv --turn left   (CSV grid)",
)
@cli_errors
def fuzzy(
    rules: Annotated[bool, typer.Option("--rules", help="Print the rule tables.")] = False,
    eval_spec: Annotated[
        str | None,
        typer.Option("--eval", help="Evaluate both engines at 'd=METRES,theta=DEGREES'."),
    ] = None,
    turn: Annotated[
        str, typer.Option(help="Turn direction for --eval/--surface: right or left.")
    ] = "right",
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Directory for the PNG figures.")
    ] = None,
    surface: Annotated[
        Path | None, typer.Option("--surface", help="Write the d × θ surface as a CSV grid.")
    ] = None,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """The fuzzy avoidance controller: rule tables, one evaluation, figures, surface grid.

    Heading change > 0 turns left (counter-clockwise seen from above), < 0 right.
    """
    from quadavoid import avoidance
    from quadavoid.errors import InputError

    if turn not in ("right", "left"):
        raise InputError(f"--turn must be 'right' or 'left', got {turn!r}")
    if not (rules or eval_spec or plot or surface):
        raise InputError("nothing to do: give --rules, --eval, --plot or --surface (see --help)")
    definition = avoidance.default_definition()
    report: dict[str, Any] = {}
    if rules:
        report["rules"] = {t: definition.system(t).rules_text() for t in ("right", "left")}
    if eval_spec:
        d, theta = _parse_fuzzy_eval(eval_spec)
        report["eval"] = avoidance.engines.compare_engines(d, theta, turn, definition)
    if plot is not None or surface is not None:
        report["written"] = _fuzzy_write(definition, plot, surface, turn, force)
    if json_out:
        print_json(report)
        return
    for t, lines in report.get("rules", {}).items():
        console.print(f"[bold]{t} turn[/bold]")
        for line in lines:
            console.print("  " + line, highlight=False)
    if "eval" in report:
        e = report["eval"]
        console.print(
            f"d {e['d_m']} m  θ {e['theta_deg']}°  {e['turn']} turn:  compiled "
            f"{e['compiled']['heading_change_deg']:+.4f}°  skfuzzy "
            f"{e['skfuzzy']['heading_change_deg']:+.4f}°  |diff| {e['abs_diff_deg']:.2e}°"
        )
    for path in report.get("written", []):
        console.print(f"wrote {path}")


def _fuzzy_write(
    definition: Any, plot: Path | None, surface: Path | None, turn: str, force: bool
) -> list[str]:
    from quadavoid.avoidance import plots
    from quadavoid.avoidance.engines import CompiledEngine
    from quadavoid.errors import InputError
    from quadavoid.fileio import check_writable, write_text_atomic, write_with_atomic

    engine = CompiledEngine(definition)
    figures: dict[Path, Any] = {}
    if plot is not None:
        if plot.exists() and not plot.is_dir():
            raise InputError(f"--plot {plot} exists and is not a directory")
        for name, fig in plots.membership_figures(definition).items():
            figures[plot / f"{name}.png"] = fig
        for t in ("right", "left"):
            figures[plot / f"surface_{t}.png"] = plots.surface_figure(*engine.surface(t), t)
    targets = [*figures, *([surface] if surface is not None else [])]
    for path in targets:
        check_writable(path, force=force)  # all or nothing: check every output first
    written = []
    for path, fig in figures.items():
        write_with_atomic(path, lambda tmp, fig=fig: fig.savefig(tmp, format="png"), force=force)
        written.append(str(path))
    if surface is not None:
        write_text_atomic(surface, plots.surface_csv(*engine.surface(turn)), force=force)
        written.append(str(surface))
    return written


# ---------------------------------------------------------------------------------------------
# reconstruct: two-view reconstruction (section 2)
# ---------------------------------------------------------------------------------------------


@app.command(
    epilog="Examples:\n\n"
    "  quadavoid reconstruct ../shared/datasets/kitti_odometry_07_frames0000-0059 --out rec/\n\n"
    "  quadavoid reconstruct corridor/ --camera camera.yaml --pairs 0:1 --baseline 0.3 "
    "--attitude 0,0,45 --position 0,0,1.5 --out rec/ --rerun rec/pair.rrd\n\n"
    "  quadavoid reconstruct scene/ --pairs all --step 5 --method paper --check pycolmap --json\n\n"
    "Outputs in --out: reconstruction.json (the --json object plus the file list) and, per pair "
    "that succeeded, pairs/IIII_JJJJ/points.ply (camera-1 frame), points_base.ply (Eq. 6, with "
    "--attitude/--position) and a COLMAP text model pairs/IIII_JJJJ/colmap/. Exit code 0 when "
    "at least one pair succeeded, 1 when none did, 2 on bad input.",
)
@cli_errors
def reconstruct(
    scene: Annotated[
        Path,
        typer.Argument(
            help="A folder of images (with --camera) or any dataset layout quadavoid reads.",
            show_default=False,
        ),
    ],
    camera: Annotated[
        Path | None,
        typer.Option(help="Camera model (OpenCV YAML from 'quadavoid calibrate')."),
    ] = None,
    pairs: Annotated[
        str, typer.Option(help="'consecutive', 'all' or one pair I:J (0-based frame indices).")
    ] = "consecutive",
    step: Annotated[int, typer.Option(help="Use every K-th frame.")] = 1,
    method: Annotated[
        str,
        typer.Option(
            help="'paper' (8-point + RANSAC + SVD + Eq. 4, no refinement) or 'refined' "
            "(+ LO-RANSAC and nonlinear refinement of R, t)."
        ),
    ] = "refined",
    baseline: Annotated[
        float | None,
        typer.Option(help="Distance between the two camera centres, m (when no ground truth)."),
    ] = None,
    attitude: Annotated[
        str | None,
        typer.Option(help="Body attitude φ,θ,ψ (roll, pitch, yaw) at image 1, degrees (Eq. 6)."),
    ] = None,
    position: Annotated[
        str | None, typer.Option(help="Body position x,y,z in the base frame at image 1, m.")
    ] = None,
    max_error: Annotated[
        float, typer.Option(help="RANSAC inlier threshold (Sampson distance), px.")
    ] = 1.0,
    seed: Annotated[int, typer.Option(help="RANSAC random seed.")] = 0,
    max_features: Annotated[
        int, typer.Option(help="SIFT: keep the strongest N keypoints per image; 0 keeps all.")
    ] = 0,
    contrast_threshold: Annotated[
        float, typer.Option(help="SIFT contrast threshold (OpenCV's); lower finds more.")
    ] = 0.04,
    first_octave: Annotated[
        int,
        typer.Option(
            help="SIFT's first octave: -1 upsamples 2× (finest keypoints), 0 starts at full "
            "resolution (~4× faster; enough on large street images, not on small objects)."
        ),
    ] = -1,
    check: Annotated[
        str | None,
        typer.Option(help="'pycolmap': also run pycolmap on the same matches and compare."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder (see below).")
    ] = None,
    rerun: Annotated[
        Path | None,
        typer.Option("--rerun", help="Save a rerun recording (.rrd): images, matches, cameras."),
    ] = None,
    verbose: Annotated[bool, typer.Option("--verbose", help="Show pycolmap's log.")] = False,
    json_out: JsonOpt = False,
    force: ForceOpt = False,
) -> None:
    """Two-view reconstruction: SIFT, normalized 8-point + RANSAC, R and t, Eq. 4 points."""
    from quadavoid.recon import FeatureOptions, ReconstructionError, TwoViewOptions
    from quadavoid.recon.run import pairs_from_spec, parse_triple, reconstruct_scene

    if check not in (None, "pycolmap"):
        raise ReconstructionError(f"--check supports only 'pycolmap', got {check!r}")
    try:
        options = TwoViewOptions(method=method, max_error_px=max_error, seed=seed)
        feature_options = FeatureOptions(
            max_features=max_features,
            contrast_threshold=contrast_threshold,
            first_octave=first_octave,
        )
    except ValueError as exc:
        raise ReconstructionError(str(exc)) from None
    att, pos = parse_triple(attitude, "--attitude"), parse_triple(position, "--position")
    if check == "pycolmap":
        from quadavoid.deps import import_pycolmap

        import_pycolmap(min_log_level=0 if verbose else 2)
    from quadavoid.datasets import load_scene

    data = load_scene(scene, camera=camera)
    total = len(pairs_from_spec(pairs, len(data), step))
    with progress_bar("reconstructing pairs", total, enabled=not json_out) as bar:
        doc = reconstruct_scene(
            data,
            pairs=pairs,
            step=step,
            options=options,
            feature_options=feature_options,
            baseline_m=baseline,
            attitude_deg=att,
            position_m=pos,
            check_pycolmap=check == "pycolmap",
            out_dir=out,
            rerun_path=rerun,
            force=force,
            on_pair=lambda _: bar(),
        )
    if json_out:
        print_json(doc)
    else:
        _print_reconstruction(doc)
    if doc["summary"]["pairs_ok"] == 0:
        reasons = sorted({p["reason"] for p in doc["pairs"]})
        raise fail(f"no pair could be reconstructed: {'; '.join(reasons)}", code=1)


def _print_reconstruction(doc: dict[str, Any]) -> None:
    from rich.table import Table

    def f(v: Any, fmt: str) -> str:
        return "" if v is None else format(v, fmt)

    table = Table(title="pairs")
    for col in ("pair", "status", "matches", "inliers", "points", "rms px", "rot°", "t dir°", "ms"):
        table.add_column(col, justify="left" if col in ("pair", "status") else "right")
    for p in doc["pairs"]:
        ok = p["status"] == "ok"
        table.add_row(
            f"{p['i']}-{p['j']}",
            "ok" if ok else "[red]failed[/red]",
            str(p["num_matches"]),
            str(p["num_inliers"]),
            str(p["num_points"]),
            f(p["reproj_rms_px"], ".3f"),
            f(p["rot_err_deg"], ".3f"),
            f(p["trans_dir_err_deg"], ".2f"),
            f(1e3 * p["time_s"]["total"], ".0f"),
        )
    console.print(table)
    for p in doc["pairs"]:
        if p["status"] != "ok":
            console.print(f"[red]{p['image1']} – {p['image2']}[/red]: {p['reason']}")
    s = doc["summary"]
    line = f"{s['pairs_ok']} pairs ok, {s['pairs_failed']} failed"
    if s["rot_err_deg"]["median"] is not None:
        line += (
            f"; rotation error median {s['rot_err_deg']['median']:.3f}° "
            f"(p90 {s['rot_err_deg']['p90']:.3f}°), translation direction median "
            f"{s['trans_dir_err_deg']['median']:.2f}° (p90 {s['trans_dir_err_deg']['p90']:.2f}°)"
        )
    console.print(line)
    if "pycolmap_rot_diff_deg" in s and s["pycolmap_rot_diff_deg"]["median"] is not None:
        console.print(
            f"vs pycolmap: rotation difference median {s['pycolmap_rot_diff_deg']['median']:.3f}°, "
            f"translation direction {s['pycolmap_trans_dir_diff_deg']['median']:.2f}°"
        )
    for name, path in (doc.get("files") or {}).items():
        if name == "reconstruction":
            console.print(f"wrote {path}")
    if doc.get("files"):
        console.print(f"wrote {len(doc['files']['pairs'])} point clouds and COLMAP models")
    if doc.get("rerun"):
        console.print(f"wrote {doc['rerun']}")


# ---------------------------------------------------------------------------------------------
# view: open a recording in rerun's viewer
# ---------------------------------------------------------------------------------------------


def viewer_argv(
    exe: Path, recording: Path, web: bool, bind: str, port: int, grpc_port: int
) -> list[str]:
    """The rerun CLI call for ``quadavoid view`` (its servers bound to ``bind`` only)."""
    if not web:
        return [str(exe), str(recording)]
    return [
        str(exe),
        "--web-viewer",
        "--bind",
        bind,
        "--web-viewer-port",
        str(port),
        "--port",
        str(grpc_port),
        str(recording),
    ]


def _check_recording(path: Path) -> None:
    from quadavoid.errors import InputError

    if not path.is_file():
        raise InputError(f"no recording at {path}")
    with open(path, "rb") as fh:
        magic = fh.read(4)
    if not magic.startswith(b"RRF"):  # rerun's file header: RRF0, RRF1, RRF2, …
        raise InputError(f"{path} is not a rerun recording (.rrd): it has no RRF header")


def _check_port_free(bind: str, port: int, option: str) -> None:
    import socket

    from quadavoid.errors import InputError

    with socket.socket(socket.AF_INET6 if ":" in bind else socket.AF_INET) as sock:
        try:
            sock.bind((bind, port))
        except OSError as exc:
            raise InputError(
                f"cannot listen on {bind}:{port} ({exc.strerror}); choose another {option}"
            ) from None


@app.command(
    epilog="Examples:\n\n"
    "  quadavoid view rec/pair.rrd\n\n"
    "  quadavoid view demo_flight/flight.rrd --web --port 9090\n\n"
    "The native viewer needs a display; --web serves rerun's web viewer on --bind (127.0.0.1 by "
    "default, never all interfaces unless asked) and prints the address to open. Ctrl-C stops it.",
)
@cli_errors
def view(
    recording: Annotated[
        Path,
        typer.Argument(
            help="A .rrd file from 'reconstruct --rerun' or 'fly --rerun'.", show_default=False
        ),
    ],
    web: Annotated[
        bool, typer.Option("--web", help="Serve the web viewer instead of opening a window.")
    ] = False,
    bind: Annotated[str, typer.Option(help="Address the web viewer listens on.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="HTTP port of the web viewer.")] = 9090,
    grpc_port: Annotated[
        int, typer.Option(help="Port of rerun's data server the web viewer reads from.")
    ] = 9876,
) -> None:
    """Open a recording (images, keypoints, cameras, clouds, flights) in rerun's viewer."""
    import os
    import subprocess

    from quadavoid.deps import rerun_viewer_binary
    from quadavoid.errors import InputError

    _check_recording(recording)
    exe = rerun_viewer_binary()
    if web:
        for p, option in ((port, "--port"), (grpc_port, "--grpc-port")):
            if not 0 < p < 65536:
                raise InputError(f"{option} must be a port number in 1..65535, got {p}")
        if port == grpc_port:
            raise InputError("--port and --grpc-port must differ")
        _check_port_free(bind, port, "--port")
        _check_port_free(bind, grpc_port, "--grpc-port")
        host = f"[{bind}]" if ":" in bind else bind
        err_console.print(f"serving the web viewer at http://{host}:{port} (Ctrl-C stops it)")
    elif sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise InputError("no display for the native viewer (DISPLAY is unset): use --web")
    argv = viewer_argv(exe, recording, web, bind, port, grpc_port)
    try:
        code = subprocess.call(argv)
    except KeyboardInterrupt:
        code = 0
    if code != 0:
        raise typer.Exit(code=code)


# ---------------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------------


def _silence_native_stderr() -> None:
    """Point file descriptor 2 at /dev/null for the native libraries (libpng, libjpeg, OpenCV,
    glog in pycolmap), while Python's ``sys.stderr`` keeps writing to the real stderr."""
    try:
        saved = os.dup(2)
    except OSError:
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)
    encoding = getattr(sys.stderr, "encoding", None) or "utf-8"
    sys.stderr = open(saved, "w", buffering=1, encoding=encoding, errors="backslashreplace")


def _click_exception_types() -> tuple[type[BaseException], type[BaseException]]:
    """Click's ClickException and Abort as this Typer version ships them (vendored or not)."""
    mro = typer.BadParameter.__mro__
    click_exception = next(c for c in mro if c.__name__ == "ClickException")
    return click_exception, typer.Abort


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point: one line and exit 2 for usage errors too."""
    args = sys.argv[1:] if argv is None else argv
    # Decided before parsing: the command's imports may already load chatty native libraries.
    if not any(a in ("-v", "--verbose") for a in args):
        _silence_native_stderr()
    signal.signal(signal.SIGTERM, _on_sigterm)
    click_exception, abort = _click_exception_types()
    command = typer.main.get_command(app)
    try:
        code = command.main(args=args, prog_name="quadavoid", standalone_mode=False)
    except click_exception as exc:
        ctx = getattr(exc, "ctx", None)
        hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        sys.stderr.write(f"error: {_one_line(exc.format_message())}{hint}\n")
        sys.exit(getattr(exc, "exit_code", 2) or 2)
    except (KeyboardInterrupt, abort):
        sys.stderr.write("error: interrupted\n")
        sys.exit(130)
    except Terminated:
        sys.stderr.write("error: terminated\n")
        sys.exit(143)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
