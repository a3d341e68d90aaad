"""The reconstruct action and every recon options class: typed errors naming field and value,
and the action's report and files against a rendered scene's exact truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from quadavoid import datasets
from quadavoid.errors import OptionsError, OutputExistsError
from quadavoid.recon import FeatureOptions, MatchOptions, ReconstructionError, TwoViewOptions
from quadavoid.recon.actions import ReconstructOptions, reconstruct
from quadavoid.recon.metrics import rotation_error_deg

NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize(
    "cls, kwargs, field",
    [
        (FeatureOptions, {"max_features": -5}, "max_features"),
        (FeatureOptions, {"max_features": 2.5}, "max_features"),
        (FeatureOptions, {"contrast_threshold": 0}, "contrast_threshold"),
        (FeatureOptions, {"contrast_threshold": NAN}, "contrast_threshold"),
        (FeatureOptions, {"edge_threshold": -1}, "edge_threshold"),
        (FeatureOptions, {"first_octave": 1}, "first_octave"),
        (MatchOptions, {"ratio": 0}, "ratio"),
        (MatchOptions, {"ratio": 1.5}, "ratio"),
        (MatchOptions, {"ratio": NAN}, "ratio"),
        (MatchOptions, {"mutual": "yes"}, "mutual"),
        (TwoViewOptions, {"method": "colmap"}, "method"),
        (TwoViewOptions, {"estimator": "homography"}, "estimator"),
        (TwoViewOptions, {"max_error_px": -1}, "max_error_px"),
        (TwoViewOptions, {"max_error_px": INF}, "max_error_px"),
        (TwoViewOptions, {"confidence": 1.0}, "confidence"),
        (TwoViewOptions, {"min_num_matches": 7}, "min_num_matches"),
        (TwoViewOptions, {"min_front_ratio": 1.2}, "min_front_ratio"),
        (TwoViewOptions, {"min_tri_angle_deg": NAN}, "min_tri_angle_deg"),
        (TwoViewOptions, {"refine_loss": "l3"}, "refine_loss"),
        (TwoViewOptions, {"seed": -1}, "seed"),
        (TwoViewOptions, {"seed": 1.5}, "seed"),
    ],
)
def test_recon_options_raise_options_error_naming_field_and_value(cls, kwargs, field):
    with pytest.raises(OptionsError) as info:
        cls(**kwargs)
    assert info.value.field == field
    message = str(info.value)
    assert message.startswith(f"{field} ")
    value = next(iter(kwargs.values()))
    assert repr(value) in message or str(value) in message


SCENE = Path("scene")


@pytest.mark.parametrize(
    "kwargs, field, fragment",
    [
        ({"pairs": ((3, 1),)}, "pairs", "i < j"),
        ({"pairs": ((1, 1),)}, "pairs", "i < j"),
        ({"pairs": ((0, 1), (0, 1))}, "pairs", "given twice"),
        ({"pairs": ((-1, 2),)}, "pairs", ">= 0"),
        ({"pairs": ((0.0, 1),)}, "pairs", "two frame indices"),
        ({"pairs": ()}, "pairs", "non-empty"),
        ({"pairs": ((0, 1),), "all_pairs": True}, "all_pairs", "exclude"),
        ({"step": 0}, "step", ">= 1"),
        ({"step": 1.5}, "step", "integer"),
        ({"baseline_m": -1.0}, "baseline_m", "> 0"),
        ({"baseline_m": NAN}, "baseline_m", "finite"),
        ({"attitude_deg": (0.0, 0.0)}, "attitude_deg", "3 finite numbers"),
        ({"attitude_deg": (0.0, NAN, 0.0), "position_m": (0, 0, 0)}, "attitude_deg", "finite"),
        ({"attitude_deg": (0.0, 0.0, 45.0)}, "position_m", "go together"),
        ({"position_m": (1.0, 2.0, 3.0)}, "attitude_deg", "go together"),
        ({"check": "opencv"}, "check", "one of ('pycolmap',)"),
        ({"scene": "scene"}, "scene", "Path"),
        ({"two_view": "refined"}, "two_view", "TwoViewOptions"),
    ],
)
def test_reconstruct_options_are_validated(kwargs, field, fragment):
    with pytest.raises(OptionsError, match=f"^{field} .*{_re(fragment)}") as info:
        ReconstructOptions(**{"scene": SCENE, **kwargs})
    assert info.value.field == field


def _re(text):
    import re

    return re.escape(text)


def test_pairs_text_is_how_the_report_names_the_selection():
    assert ReconstructOptions(SCENE).pairs_text == "consecutive"
    assert ReconstructOptions(SCENE, all_pairs=True).pairs_text == "all"
    assert ReconstructOptions(SCENE, pairs=((40, 41),)).pairs_text == "40:41"
    assert ReconstructOptions(SCENE, pairs=((0, 2), (1, 3))).pairs_text == "0:2,1:3"


def test_reconstruct_action_report_files_and_truth(short_demo, tmp_path):
    scene = datasets.load_scene(short_demo)
    out = tmp_path / "rec"
    calls = []
    report = reconstruct(
        ReconstructOptions(
            short_demo,
            pairs=((0, 1), (2, 3)),
            attitude_deg=(0.0, 0.0, 45.0),
            position_m=(1.0, 2.0, 1.5),
            out_dir=out,
        ),
        progress=lambda stage, done, total: calls.append((stage, done, total)),
    )
    assert calls == [("reconstructing pairs", 1, 2), ("reconstructing pairs", 2, 2)]
    assert report.pairs_ok == 2 and report.failure_reasons == []
    doc = report.to_dict()
    assert list(doc) == ["pairs", "summary", "scene", "options", "files"]
    assert doc["options"]["pairs"] == "0:1,2:3"
    assert doc["options"]["attitude_deg"] == [0.0, 0.0, 45.0]
    assert doc["scene"]["ground_truth"] is True and doc["scene"]["frames"] == len(scene)
    for p in doc["pairs"]:
        R_true, t_true = scene.relative_pose(p["i"], p["j"])
        assert rotation_error_deg(np.array(p["R_cam2_from_cam1"]), R_true) < 0.1
        # metric translation from the ground-truth baseline
        np.testing.assert_allclose(np.linalg.norm(p["t_cam2_from_cam1_m"]), np.linalg.norm(t_true))
    saved = json.loads((out / "reconstruction.json").read_text())
    assert saved["pairs"] == doc["pairs"] and saved["files"] == doc["files"]
    assert set(doc["files"]["pairs"]) == {"0000_0001", "0002_0003"}
    for entry in doc["files"]["pairs"].values():
        assert {"points", "points_base", "colmap"} <= set(entry)
    json.dumps(doc, allow_nan=False)
    with pytest.raises(OutputExistsError):
        reconstruct(ReconstructOptions(short_demo, pairs=((0, 1),), out_dir=out))


def test_reconstruct_action_refuses_pairs_outside_the_scene(short_demo):
    with pytest.raises(ReconstructionError, match=r"pairs: \(0, 999\) is not two frames"):
        reconstruct(ReconstructOptions(short_demo, pairs=((0, 999),)))


def test_output_folder_is_all_or_nothing(short_demo, tmp_path, monkeypatch):
    import quadavoid.recon.export as export

    out = tmp_path / "rec"
    (out / "pairs" / "0002_0003").mkdir(parents=True)
    (out / "pairs" / "0002_0003" / "points.ply").write_text("stale")
    calls = []
    with pytest.raises(OutputExistsError, match="rec already exists"):
        reconstruct(
            ReconstructOptions(short_demo, out_dir=out),
            progress=lambda *a: calls.append(a),
        )
    assert calls == []  # refused before any work
    real = export.write_ply

    def failing(path, *a, **k):
        if "0001_0002" in str(path):
            raise KeyboardInterrupt  # as a SIGINT in the write phase
        return real(path, *a, **k)

    monkeypatch.setattr(export, "write_ply", failing)
    fresh = tmp_path / "fresh"
    with pytest.raises(KeyboardInterrupt):
        reconstruct(ReconstructOptions(short_demo, pairs=((0, 1), (1, 2)), out_dir=fresh))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]  # nothing half-written
    monkeypatch.setattr(export, "write_ply", real)
    rrd = out / "pair.rrd"
    report = reconstruct(
        ReconstructOptions(short_demo, pairs=((0, 1),), out_dir=out, rerun_path=rrd, force=True)
    )
    assert not (out / "pairs" / "0002_0003").exists()  # the stale folder was replaced whole
    assert rrd.is_file() and report.rerun == str(rrd)
    assert report.files["pairs"]["0000_0001"]["points"] == str(out / "pairs/0000_0001/points.ply")
    assert json.loads((out / "reconstruction.json").read_text())["rerun"] == str(rrd)
