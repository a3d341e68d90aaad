"""The dataset actions and the readers' bad input: options errors naming the field, malformed
files named with file and field, all-or-nothing folders under concurrent writers."""

from __future__ import annotations

import json
import shutil
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from quadavoid.datasets import DatasetError, load_scene
from quadavoid.datasets.actions import (
    FetchOptions,
    ImportOptions,
    SceneOptions,
    SynthOptions,
    import_scene,
    info,
    list_datasets,
    synth,
    verify,
)
from quadavoid.datasets.render import RenderOptions
from quadavoid.errors import OptionsError, OutputExistsError
from quadavoid.fileio import staged_dir

NAN = float("nan")
OUT = Path("out")


@pytest.mark.parametrize(
    "cls, kwargs, field",
    [
        (SynthOptions, {"noise_sigma": -1.0}, "noise_sigma"),
        (SynthOptions, {"noise_sigma": NAN}, "noise_sigma"),
        (SynthOptions, {"blur_sigma": -1.0}, "blur_sigma"),
        (SynthOptions, {"blur_sigma": float("inf")}, "blur_sigma"),
        (SynthOptions, {"frames": 1}, "frames"),
        (SynthOptions, {"frames": 2.5}, "frames"),
        (SynthOptions, {"seed": -3}, "seed"),
        (SynthOptions, {"out": "out"}, "out"),
        (ImportOptions, {"source": Path("src"), "format": "colmap"}, "format"),
        (ImportOptions, {"source": Path("src"), "camera": "cam.yaml"}, "camera"),
        (SceneOptions, {"path": Path("p"), "format": "tum"}, "format"),
        (FetchOptions, {"name": "", "data_dir": Path("d")}, "name"),
        (
            FetchOptions,
            {"name": "x", "data_dir": Path("d"), "allow_unverified": "yes"},
            "allow_unverified",
        ),
    ],
)
def test_options_errors_name_the_field_and_value(cls, kwargs, field):
    if cls in (SynthOptions, ImportOptions):
        kwargs = {"out": OUT, **kwargs}
    with pytest.raises(OptionsError) as info_:
        cls(**kwargs)
    assert info_.value.field == field
    assert str(info_.value).startswith(f"{field} ")


def test_render_options_are_validated():
    for kwargs, field in (
        ({"noise_sigma": -0.5}, "noise_sigma"),
        ({"blur_sigma": NAN}, "blur_sigma"),
        ({"background": 300}, "background"),
        ({"background": 1.5}, "background"),
    ):
        with pytest.raises(OptionsError) as info_:
            RenderOptions(**kwargs)
        assert info_.value.field == field


def test_synth_info_verify_import_reports(tmp_path):
    stages = []
    report = synth(
        SynthOptions(tmp_path / "s", frames=2, noise_sigma=0.0),
        lambda s, d, t: stages.append((s, d, t)),
    )
    assert stages == [("rendering demo", 1, 2), ("rendering demo", 2, 2)]
    assert report.frames == 2 and report.to_dict()["format"] == "quadavoid"
    assert report.to_dict() == info(SceneOptions(tmp_path / "s")).to_dict()
    v = verify(SceneOptions(tmp_path / "s"))
    assert v.ok and v.to_dict()["checksums_checked"] == 2
    imported = import_scene(ImportOptions(tmp_path / "s", tmp_path / "copy"))
    assert imported.source_format == "quadavoid" and imported.frames == 2
    with pytest.raises(OutputExistsError):
        import_scene(ImportOptions(tmp_path / "s", tmp_path / "copy"))
    names = [d["name"] for d in list_datasets().to_dict()["datasets"]]
    assert "kitti-odometry" in names and "demo" in list_datasets().synthetic_scenes


# -- malformed files -----------------------------------------------------------------------


def _euroc(tmp_path, timestamps):
    cam = tmp_path / "euroc" / "mav0" / "cam0"
    (cam / "data").mkdir(parents=True)
    rows = []
    for k, ts in enumerate(timestamps):
        name = f"{k}.png"
        cv2.imwrite(str(cam / "data" / name), np.zeros((48, 64), np.uint8))
        rows.append(f"{ts},{name}")
    (cam / "data.csv").write_text("#timestamp [ns],filename\n" + "\n".join(rows) + "\n")
    (cam / "sensor.yaml").write_text(
        "%YAML:1.0\ncamera_model: pinhole\ndistortion_model: radial-tangential\n"
        "intrinsics: [100, 100, 32, 24]\ndistortion_coefficients: [0, 0, 0, 0]\n"
        "resolution: [64, 48]\nT_BS:\n  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n"
    )
    return tmp_path / "euroc"


def test_euroc_timestamp_that_is_not_a_number_names_file_and_row(tmp_path):
    root = _euroc(tmp_path, ["1403715273262142976", "notanumber"])
    with pytest.raises(DatasetError, match=r"data\.csv: frame 2: timestamp must be an integer"):
        load_scene(root)
    ok = _euroc(tmp_path / "b", ["1000000000", "1500000000"])
    np.testing.assert_allclose(load_scene(ok).timestamps, [1.0, 1.5])


def test_scene_json_with_bad_values(tmp_path):
    synth(SynthOptions(tmp_path / "s", frames=2, noise_sigma=0.0))
    for mutate, fragment in (
        (lambda m: m["frames"][1].update(timestamp="soon"), "frame 1: timestamp must be seconds"),
        (lambda m: m.update(T_body_from_cam=[[1, 2]]), "T_body_from_cam must be a finite 4x4"),
        (lambda m: m.update(frames={"a": 1}), "frames must be a list"),
        (lambda m: m["frames"].__setitem__(0, "frame"), "frame 0 is malformed"),
    ):
        copy = tmp_path / "copy"
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(tmp_path / "s", copy)
        meta = json.loads((copy / "scene.json").read_text())
        mutate(meta)
        (copy / "scene.json").write_text(json.dumps(meta))
        with pytest.raises(DatasetError, match=fragment):
            load_scene(copy)
    (copy / "scene.json").write_text("[1, 2]")
    with pytest.raises(DatasetError, match="expected a JSON object"):
        load_scene(copy)


def test_camera_file_that_is_not_opencv_yaml_is_a_dataset_error(tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.zeros((48, 64), np.uint8))
    bad = tmp_path / "camera.yaml"
    bad.write_text("just some notes\n")
    with pytest.raises(
        DatasetError, match=r"camera\.yaml is not a camera file \(OpenCV YAML/XML/JSON"
    ):
        load_scene(folder, camera=bad)


# -- all-or-nothing folders ------------------------------------------------------------------


def test_two_concurrent_writers_one_wins_nothing_mixed(tmp_path):
    target = tmp_path / "out"
    both_inside = threading.Barrier(2)
    results: dict[str, str] = {}

    def writer(tag):
        try:
            with staged_dir(target, force=False) as tmp:
                (tmp / "who.txt").write_text(tag)
                both_inside.wait(timeout=30)  # both passed the first existence check
            results[tag] = "won"
        except OutputExistsError as exc:
            results[tag] = str(exc)

    threads = [threading.Thread(target=writer, args=(t,)) for t in ("a", "b")]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    winners = [t for t, r in results.items() if r == "won"]
    assert len(winners) == 1, results
    loser = ({"a", "b"} - set(winners)).pop()
    assert "already exists" in results[loser]
    assert (target / "who.txt").read_text() == winners[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temporary left


def test_force_over_a_plain_file_leaves_nothing_hidden(tmp_path):
    target = tmp_path / "out"
    target.write_text("an old file")
    with staged_dir(target, force=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert target.is_dir() and (target / "new.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_interrupted_writer_leaves_nothing(tmp_path):
    target = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt), staged_dir(target, force=False) as tmp:
        (tmp / "partial.txt").write_text("half")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
