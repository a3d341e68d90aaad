"""One vocabulary across commands: --frames for frame pairs (reconstruct's old --pairs still
read), --count for synth's number of frames, --figure-format, and shell completion."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from quadavoid.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def demo_frames(tmp_path_factory):
    out = tmp_path_factory.mktemp("v") / "scene"
    result = runner.invoke(
        app, ["dataset", "synth", "--scene", "demo", "--count", "8", "--out", str(out), "--json"]
    )
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["frames"] == 8
    return out


def test_synth_reads_its_old_frames_flag(tmp_path):
    out = tmp_path / "old"
    result = runner.invoke(
        app, ["dataset", "synth", "--scene", "empty", "--frames", "2", "--out", str(out), "--json"]
    )
    assert result.exit_code == 0, result.stderr
    assert json.loads(result.stdout)["frames"] == 2


@pytest.mark.slow
def test_reconstruct_frames_and_its_old_pairs_flag_agree(demo_frames):
    new = runner.invoke(app, ["reconstruct", str(demo_frames), "--frames", "0:1", "--json"])
    old = runner.invoke(app, ["reconstruct", str(demo_frames), "--pairs", "0:1", "--json"])
    assert new.exit_code == old.exit_code == 0, new.stderr + old.stderr
    assert "--pairs is the old name of --frames" in old.stderr
    assert "--pairs" not in new.stderr
    a, b = json.loads(new.stdout)["pairs"], json.loads(old.stdout)["pairs"]
    assert [(p["i"], p["j"]) for p in a] == [(0, 1)]
    assert a[0]["R_cam2_from_cam1"] == b[0]["R_cam2_from_cam1"]
    both = runner.invoke(
        app, ["reconstruct", str(demo_frames), "--frames", "0:1", "--pairs", "0:1"]
    )
    assert both.exit_code == 2 and "--frames only" in both.stderr
    bad = runner.invoke(app, ["reconstruct", str(demo_frames), "--frames", "1:0"])
    assert bad.exit_code == 2 and "--frames expects I:J" in bad.stderr


def test_help_shows_the_new_names_only():
    recon = runner.invoke(app, ["reconstruct", "--help"], terminal_width=200).stdout
    assert "--frames" in recon and "--pairs " not in recon
    synth = runner.invoke(app, ["dataset", "synth", "--help"], terminal_width=200).stdout
    assert "--count" in synth and "--frames" not in synth
    for command in ("fly", "fuzzy"):
        assert (
            "--figure-format" in runner.invoke(app, [command, "--help"], terminal_width=200).stdout
        )


def test_figure_format_is_checked():
    result = runner.invoke(app, ["fuzzy", "--plot", "--out", "figs", "--figure-format", "gif"])
    assert result.exit_code == 2 and "--figure-format must be one of png, svg, pdf" in result.stderr


def _complete(words: str) -> list[str]:
    env = dict(
        os.environ,
        _QUADAVOID_COMPLETE="complete_bash",
        COMP_WORDS=words,
        COMP_CWORD=str(len(words.split(" ")) - 1),
    )
    done = subprocess.run(
        [sys.executable, "-c", "from quadavoid.cli import main; main()"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_shell_completion_completes_commands_and_options():
    assert _complete("quadavoid rec") == ["reconstruct"]
    assert set(_complete("quadavoid dataset ")) >= {"import", "synth", "fetch", "verify"}
    options = _complete("quadavoid reconstruct --fr")
    assert options == ["--frames"]  # not the hidden --pairs
    # The shell named: by default typer detects it from the process tree (shellingham), which
    # fails under some test runners' process trees; typer's own switch asks for the name.
    env = dict(os.environ, _TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION="1")
    shown = subprocess.run(
        [sys.executable, "-c", "from quadavoid.cli import main; main()", "--show-completion",
         "bash"], env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert shown.returncode == 0, shown.stderr
    assert "_QUADAVOID_COMPLETE=complete_bash" in shown.stdout


def _all_commands(group, prefix=()):
    import click

    for name, cmd in group.commands.items():
        if isinstance(cmd, click.Group):
            yield from _all_commands(cmd, (*prefix, name))
        else:
            yield (*prefix, name), cmd


def test_plot_is_a_flag_and_figures_go_to_out_everywhere():
    import typer

    seen = []
    for name, cmd in _all_commands(typer.main.get_command(app)):
        params = {opt: p for p in cmd.params for opt in getattr(p, "opts", [])}
        if "--plot" in params:
            seen.append(name)
            assert params["--plot"].is_flag, f"{' '.join(name)}: --plot should be a flag"
            assert "--out" in params, f"{' '.join(name)}: --plot writes into --out"
    assert ("fly",) in seen and ("fuzzy",) in seen


def test_fuzzy_plot_writes_into_out(tmp_path):
    out = tmp_path / "figs"
    result = runner.invoke(app, ["fuzzy", "--plot", "--out", str(out), "--json"])
    assert result.exit_code == 0, result.stderr
    assert (out / "fig5_distance.png").read_bytes()[:4] == b"\x89PNG"
