"""The campaign's staging folder: rows stream, read back exactly, resume checks its parameters."""

from __future__ import annotations

import pytest

from quadavoid.errors import OptionsError, OutputExistsError
from quadavoid.sim.campaign import (
    ROW_FIELDS,
    _row_key,
    campaign_params,
    parse_row,
    run_campaign_folder,
)
from quadavoid.sim.executors import ExecutorOptions
from quadavoid.sim.journal import (
    FLIGHTS_FILE,
    PARAMS_FILE,
    FlightJournal,
    ResumeError,
    read_params,
    staging_dir,
)


def _row(scene, controller="fuzzy"):
    return {
        "scene": scene, "controller": controller, "vision": "points", "obstacles": 2,
        "narrowest_gap_m": 5.25, "status": "reached", "success": scene % 2 == 0,
        "collision": scene % 3 == 0, "min_clearance_m": None if scene == 1 else 0.1 + 0.2,
        "path_length_m": 33.44252987718558, "straight_line_m": 31.284271247461902,
        "path_ratio": 1 / 3, "time_s": 25.037, "vision_frames": 169, "vision_failures": 10,
        "gust_sigma": 0.033585575305464355, "pixel_sigma": 0.8107588125009608,
        "dropout": 1e-17, "wall_s": 61.4,
    }  # fmt: skip


PARAMS = campaign_params(4, 1, "points", ("fuzzy", "none"), "default")


def _open(folder, params=PARAMS, **kw):
    return FlightJournal.open(folder, params, ROW_FIELDS, _row_key, parse_row, **kw)


def test_rows_stream_as_they_come_and_read_back_exactly(tmp_path):
    with _open(tmp_path / "s") as j:
        for s in (2, 0, 1):
            assert j.append(_row(s))
            # Each row is on disk as soon as it is appended (a kill loses nothing finished).
            lines = (tmp_path / "s" / FLIGHTS_FILE).read_text().splitlines()
            assert lines[-1].startswith(f"{s},fuzzy,")
        assert not j.append(_row(0))  # the same (scene, controller) is never counted twice
    with _open(tmp_path / "s", resume=True) as j:
        assert j.resumed == 3
        assert j.rows == {(s, "fuzzy"): _row(s) for s in (0, 1, 2)}  # values, not just text


def test_a_row_cut_short_is_dropped_and_flown_again(tmp_path):
    with _open(tmp_path / "s") as j:
        j.append(_row(0))
        j.append(_row(1))
    path = tmp_path / "s" / FLIGHTS_FILE
    text = path.read_text()
    path.write_text(text + "2,fuzzy,points,2,5.2")  # killed in the middle of a write
    with _open(tmp_path / "s", resume=True) as j:
        assert set(j.rows) == {(0, "fuzzy"), (1, "fuzzy")}
        j.append(_row(2))
    assert path.read_text() == text + path.read_text().splitlines(keepends=True)[-1]
    with _open(tmp_path / "s", resume=True) as j:
        assert set(j.rows) == {(0, "fuzzy"), (1, "fuzzy"), (2, "fuzzy")}


def test_duplicate_lines_count_once(tmp_path):
    with _open(tmp_path / "s") as j:
        j.append(_row(0))
    path = tmp_path / "s" / FLIGHTS_FILE
    path.write_text(path.read_text() + path.read_text().splitlines(keepends=True)[1])
    with _open(tmp_path / "s", resume=True) as j:
        assert len(j.rows) == 1


@pytest.mark.parametrize(
    ("field", "params"),
    [
        ("seed", campaign_params(4, 2, "points", ("fuzzy", "none"), "default")),
        ("scenes", campaign_params(5, 1, "points", ("fuzzy", "none"), "default")),
        ("vision", campaign_params(4, 1, "oracle", ("fuzzy", "none"), "default")),
        ("controllers", campaign_params(4, 1, "points", ("fuzzy",), "default")),
    ],
)
def test_resume_refuses_other_parameters_naming_the_field(tmp_path, field, params):
    with _open(tmp_path / "s") as j:
        j.append(_row(0))
    with pytest.raises(OptionsError) as err, _open(tmp_path / "s", params, resume=True):
        pass
    assert err.value.field == field and "was made with" in str(err.value)


def test_resume_refuses_a_distribution_whose_content_changed(tmp_path):
    dist = tmp_path / "d.toml"
    dist.write_text('base = "empty"\nobstacles = [1, 3]\n')
    with _open(tmp_path / "s", campaign_params(4, 1, "points", ("fuzzy",), dist)):
        pass
    dist.write_text('base = "empty"\nobstacles = [1, 2]\n')
    edited = campaign_params(4, 1, "points", ("fuzzy",), dist)
    with pytest.raises(OptionsError) as err, _open(tmp_path / "s", edited, resume=True):
        pass
    assert err.value.field == "distribution" and "different content" in str(err.value)


def test_a_running_campaign_is_locked_and_leftovers_need_force(tmp_path):
    with _open(tmp_path / "s") as j:
        j.append(_row(0))
        with pytest.raises(OutputExistsError, match="another campaign is running"):
            with _open(tmp_path / "s", resume=True):
                pass
    with pytest.raises(OutputExistsError, match="interrupted campaign"), _open(tmp_path / "s"):
        pass
    with _open(tmp_path / "s", force=True) as j:
        assert j.rows == {}


@pytest.mark.parametrize("at", ["params", "rename"])
def test_the_staging_folder_appears_whole_or_not_at_all(tmp_path, monkeypatch, at):
    """An interruption while a campaign makes its staging folder leaves nothing behind (no
    folder that looks resumable but cannot be read); once the folder is there, it resumes."""
    from quadavoid.sim import journal
    from quadavoid.sim.actions import can_resume

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    if at == "params":
        monkeypatch.setattr(journal.fileio, "write_text_atomic", interrupt)
    else:
        monkeypatch.setattr(journal.os, "rename", interrupt)
    with pytest.raises(KeyboardInterrupt), _open(tmp_path / ".c.partial"):
        pass
    assert list(tmp_path.iterdir()) == [] and not can_resume(tmp_path / "c")
    monkeypatch.undo()
    with _open(tmp_path / ".c.partial"):
        pass
    assert can_resume(tmp_path / "c") and can_resume(tmp_path / ".c.partial")
    with _open(tmp_path / ".c.partial", resume=True) as j:
        assert j.rows == {} and j.resumed == 0


def test_run_campaign_folder_refuses_what_it_cannot_resume(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ResumeError, match="no interrupted campaign"):
        run_campaign_folder(out, 2, resume=True)
    out.mkdir()
    (out / "summary.json").write_text("{}")
    with pytest.raises(ResumeError, match="finished campaign"):
        run_campaign_folder(out, 2, resume=True)
    with pytest.raises(OutputExistsError):
        run_campaign_folder(out, 2)
    assert not staging_dir(out).exists()  # refused before anything was written


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: ExecutorOptions(workers=0), "workers"),
        (lambda: ExecutorOptions(backend="threads"), "backend"),
        (lambda: ExecutorOptions(backend="dask"), "address"),
        (lambda: ExecutorOptions(address="tcp://h:1"), "address"),
        (lambda: ExecutorOptions.from_cluster("local:0"), "cluster"),
        (lambda: ExecutorOptions.from_cluster("myhost:8786"), "cluster"),
        (lambda: run_campaign_folder("x", 0), "scenes"),
        (lambda: run_campaign_folder("x", 2, controllers=()), "controllers"),
        (lambda: run_campaign_folder("x", 2, controllers=("none", "none")), "controllers"),
    ],
)
def test_bad_options_name_the_field(make, field):
    with pytest.raises(OptionsError) as err:
        make()
    assert err.value.field == field


def test_cluster_text():
    assert ExecutorOptions.from_cluster("local:3") == ExecutorOptions("dask-local", 3)
    assert ExecutorOptions.from_cluster(" tcp://10.0.0.5:8786 ").address == "tcp://10.0.0.5:8786"


def test_resume_takes_the_settings_the_campaign_was_started_with(tmp_path):
    """`campaign --resume DIR` needs no settings repeated: those not given come from the
    interrupted campaign's campaign.json; those given again still must match it."""
    import json

    from typer.testing import CliRunner

    from quadavoid.cli import app
    from quadavoid.sim.actions import CAMPAIGN_DEFAULTS, campaign_settings

    params = campaign_params(2, 7, "points", ("fuzzy-plus", "none"), "dense")
    with _open(tmp_path / ".c.partial", params):
        pass
    started = {
        "scenes": 2, "seed": 7, "vision": "points", "distribution": "dense",
        "controllers": ("fuzzy-plus", "none"), "drop_uncertain": True,
    }  # fmt: skip
    assert campaign_settings(tmp_path / "c") == started
    assert campaign_settings(tmp_path / ".c.partial", seed=None) == started
    assert campaign_settings(tmp_path / "c", scenes=5) == dict(started, scenes=5)
    assert campaign_settings(None) == CAMPAIGN_DEFAULTS
    assert campaign_settings(tmp_path / "elsewhere") == CAMPAIGN_DEFAULTS

    runner = CliRunner()
    again = runner.invoke(app, ["campaign", "--resume", str(tmp_path / "c"), "--seed", "8"])
    assert again.exit_code == 2 and "seed" in again.output, again.output
    done = runner.invoke(app, ["campaign", "--resume", str(tmp_path / "c"), "--json"])
    assert done.exit_code == 0, done.output
    rows = (tmp_path / "c" / FLIGHTS_FILE).read_text().splitlines()[1:]
    assert [r.split(",")[:2] for r in rows] == [
        ["0", "fuzzy-plus"], ["0", "none"], ["1", "fuzzy-plus"], ["1", "none"]
    ]  # fmt: skip
    stored = json.loads((tmp_path / "c" / "campaign.json").read_text())
    assert stored["seed"] == 7 and stored["distribution"] == "dense"

    broken = tmp_path / ".b.partial"
    broken.mkdir()
    (broken / "campaign.json").write_text(json.dumps(dict(stored, scenes="2")))
    with pytest.raises(ResumeError, match="scenes"):
        campaign_settings(tmp_path / "b")


@pytest.mark.parametrize(
    "text, says",
    [("[1, 2]", "holds a JSON array"), ('"x"', "holds a JSON string"),
     ("null", "holds a JSON null"), ('{"format": 7}', "has format 7")],
)  # fmt: skip
def test_parameters_that_are_not_a_campaigns_say_what_they_are(tmp_path, text, says):
    (tmp_path / PARAMS_FILE).write_text(text, encoding="utf-8")
    with pytest.raises(ResumeError, match=says):
        read_params(tmp_path)
