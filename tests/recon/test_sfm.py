"""The sequence model on a rendered corridor with exact poses (datasets.synthesize), and its
options and outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadavoid.errors import OptionsError, OutputExistsError
from quadavoid.recon import sfm
from quadavoid.recon.sfm import SequenceOptions, reconstruct_sequence_model
from quadavoid.recon.trajectory_io import read_tum


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    datasets = pytest.importorskip("quadavoid.datasets")
    folder = tmp_path_factory.mktemp("render") / "empty"
    datasets.synthesize(datasets.load_world("empty"), folder, frames=16)
    return datasets.load_scene(folder)


@pytest.fixture(scope="module")
def model(corridor, tmp_path_factory):
    out = tmp_path_factory.mktemp("seq") / "out"
    opt = SequenceOptions(
        out_dir=out, rerun=True, attitude_rad=(0.0, 0.0, 0.0), position_m=(0.0, 0.0, 3.0)
    )
    return reconstruct_sequence_model(corridor, options=opt), out


@pytest.mark.slow
def test_rendered_corridor_is_one_metric_model(corridor, model):
    rep, _ = model
    assert rep.registered == len(corridor) and len(rep.segments) == 1
    m = rep.metrics
    path = m["path_length_m"]  # 22.6 m in 15 steps
    # exact poses: the trajectory is right to a few millimetres, in metres (scale from the
    # first pair's true baseline only), and the scale does not drift
    assert m["ate_rmse_m"] < 2e-3 * path
    assert m["ate_rmse_m_metric"] < 3e-3 * path
    assert abs(m["scale_drift_pct"]) < 1.0
    assert m["rot_err_deg"]["median"] < 0.1
    assert rep.main.reprojection_rms_px < 1.0


@pytest.mark.slow
def test_points_lie_on_the_true_surfaces(corridor, model):
    """Each point's depth in the first camera against the rendered depth map there."""
    rep, _ = model
    seg = rep.main
    f0 = seg.frames[0]
    assert f0 == 0
    depth = corridor.depth(0)
    X = seg.points[seg.points[:, 2] > 0]
    uv = corridor.camera.project(X)
    inside = (uv[:, 0] >= 0) & (uv[:, 0] < 639) & (uv[:, 1] >= 0) & (uv[:, 1] < 479)
    X, uv = X[inside], uv[inside]
    z_true = depth[np.rint(uv[:, 1]).astype(int), np.rint(uv[:, 0]).astype(int)]
    visible = np.isfinite(z_true) & (np.abs(X[:, 2] - z_true) < 0.5 * z_true)  # not occluded
    assert visible.sum() > 100
    rel = np.abs(X[visible, 2] - z_true[visible]) / z_true[visible]
    assert np.median(rel) < 0.01


@pytest.mark.slow
def test_outputs_open_in_their_libraries(corridor, model):
    pycolmap = pytest.importorskip("pycolmap")
    rep, out = model
    rec = pycolmap.Reconstruction(str(out / "sparse"))
    assert rec.num_reg_images() == rep.registered
    assert rec.num_points3D() == len(rep.main.points)
    assert (out / "sparse" / "images.bin").is_file() and (out / "sparse" / "images.txt").is_file()
    # COLMAP's own reprojection error of the written model, in COLMAP's pixel convention
    rec.update_point_3d_errors()
    assert rec.compute_mean_reprojection_error() < 1.0
    # the COLMAP poses are the trajectory's
    _, T = read_tum(out / "trajectory.tum")
    for k, img in enumerate(sorted(rec.images.values(), key=lambda i: i.image_id)):
        C = img.projection_center()
        assert np.allclose(C, T[k, :3, 3], atol=1e-6)
    doc = json.loads((out / "sequence.json").read_text())
    for key in (
        "frames",
        "registered",
        "segments",
        "points",
        "mean_track_length",
        "reprojection_rms_px",
        "wall_s",
        "time_s",
        "ate_rmse_m",
        "ate_rmse_m_metric",
        "rpe_trans_pct",
        "rpe_rot_deg_per_m",
        "scale_drift_pct",
    ):
        assert key in doc, key
    o3d = pytest.importorskip("open3d")
    pcd = o3d.io.read_point_cloud(str(out / "points.ply"))
    assert len(pcd.points) == len(rep.main.points) and pcd.has_colors()
    base = o3d.io.read_point_cloud(str(out / "points_base.ply"))
    # Eq. 6 with a level body at (0, 0, 3): the corridor's floor (z = 0) and ceiling (z = 7)
    # bound the points in the base frame
    z = np.asarray(base.points)[:, 2]
    assert np.percentile(z, 2) > -0.3 and np.percentile(z, 98) < 7.3
    assert (out / "sequence.rrd").stat().st_size > 0


def test_existing_outputs_are_kept_without_force(corridor, tmp_path):
    (tmp_path / "sequence.json").write_text("{}")
    with pytest.raises(OutputExistsError):
        reconstruct_sequence_model(corridor, options=SequenceOptions(out_dir=tmp_path))


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"overlap": 0}, "overlap"),
        ({"baseline_m": -1.0}, "baseline_m"),
        ({"max_reproj_error_px": 0.0}, "max_reproj_error_px"),
        ({"attitude_rad": (0.0, 0.0, 0.0)}, "attitude_rad"),
        ({"rerun": True}, "rerun"),
        ({"rerun_path": "sequence.rrd"}, "rerun_path"),
        ({"pycolmap_first_octave": 1}, "pycolmap_first_octave"),
        ({"refine_distortion": 1}, "refine_distortion"),
        ({"refine_distortion": True, "refine_intrinsics": True}, "refine_distortion"),
        ({"lens_ba_growth": 1.0}, "lens_ba_growth"),
        ({"lens_ba_growth": float("nan")}, "lens_ba_growth"),
        ({"lens_ba_growth": "1.5"}, "lens_ba_growth"),
    ],
)
def test_options_name_the_field(kw, field):
    with pytest.raises(OptionsError) as exc:
        SequenceOptions(**kw)
    assert exc.value.field == field


class _BlankFrame:
    """The corridor with one frame replaced by a uniform gray image (no keypoints)."""

    def __init__(self, scene, blank):
        self._scene, self._blank = scene, blank

    def __getattr__(self, name):
        return getattr(self._scene, name)

    def __len__(self):
        return len(self._scene)

    def image(self, i):
        img = self._scene.image(i)
        return np.full_like(img, 128) if i == self._blank else img


@pytest.mark.slow
def test_a_blank_frame_is_left_out_with_its_reason(corridor):
    rep = reconstruct_sequence_model(_BlankFrame(corridor, 6))
    doc = rep.to_dict()
    assert doc["registered"] == len(corridor) - 1
    assert len(doc["segments"]) == 1  # its neighbours match across it (overlap 5)
    status = doc["frame_status"][6]
    assert not status["registered"] and status["reason"]
    assert rep.metrics["ate_rmse_m"] < 2e-3 * rep.metrics["path_length_m"]


def _corridor_through_a_lens(tmp_path):
    """16 frames of the empty corridor rendered through a k1 = −0.05 lens, read with the same
    camera but no distortion; returns the scene and the world's (true) camera."""
    import dataclasses

    datasets = pytest.importorskip("quadavoid.datasets")
    from quadavoid.calib import Camera

    world = datasets.load_world("empty")
    cam = world.camera
    lens = Camera(cam.K, np.array([-0.05, 0.0, 0.0, 0.0]), cam.width, cam.height)
    folder = tmp_path / "lens"
    datasets.synthesize(dataclasses.replace(world, camera=lens), folder, frames=16)
    plain = Camera(cam.K, np.zeros(0), cam.width, cam.height)
    return datasets.load_scene(folder, camera=plain), cam


@pytest.mark.slow
def test_refine_distortion_finds_the_lens_the_calibration_missed(tmp_path, monkeypatch):
    """Frames rendered through a lens with k1 = −0.05 but given as a distortion-free camera:
    with the lens held (refine_distortion=False) the model bends (the scale drifts); the
    default refines a distortion-free camera's lens, finds k1 and takes the trajectory back
    to the truth. Focal length and principal point stay."""
    scene, cam = _corridor_through_a_lens(tmp_path)
    plain = reconstruct_sequence_model(scene, options=SequenceOptions(refine_distortion=False))
    sizes = []  # the segment's size at each lens refinement while it grew
    lens_ba = sfm._SegmentMapper.lens_ba

    def spy(self):
        ran = lens_ba(self)
        sizes.extend([len(self.order)] if ran else [])
        return ran

    monkeypatch.setattr(sfm._SegmentMapper, "lens_ba", spy)
    refined = reconstruct_sequence_model(scene, options=SequenceOptions())
    assert refined.to_dict()["settings"]["refine_distortion"] is True
    assert plain.to_dict()["settings"]["refine_distortion"] is False
    assert plain.main.distortion is None and plain.to_dict()["refined_distortion"] is None
    assert refined.main.lens_refused is None
    assert 15 < refined.to_dict()["distortion_shift_px"] < 40  # k1 −0.05 at 640 × 480
    k1, k2, p1, p2 = refined.main.distortion
    assert abs(k1 + 0.05) < 0.01 and max(abs(p1), abs(p2)) < 2e-3
    assert refined.to_dict()["refined_distortion"] == [k1, k2, p1, p2]
    m0, m1 = plain.metrics, refined.metrics
    # measured: ATE 0.041 m -> 0.003 m, drift -3.0 % -> 0.1 %, k1 -0.052
    assert m1["ate_rmse_m"] < 0.2 * m0["ate_rmse_m"]
    assert abs(m1["scale_drift_pct"]) < abs(m0["scale_drift_pct"])
    assert m1["rot_err_deg"]["median"] < 0.05  # rotations were right either way
    sparse = refined.main.reconstruction.cameras[1]
    assert sparse.model.name == "OPENCV"
    np.testing.assert_allclose(sparse.params[:2], cam.K[[0, 1], [0, 1]])  # f kept
    # the lens was refined while the map grew: at 6 frames, then at each 1.5x growth
    assert sizes == [6, 9, 14]


def test_choices_left_to_the_data_follow_the_camera():
    """SIFT's first octave by the frames' size, the lens refined only for a camera without
    distortion (a calibration that measured it is kept), pycolmap's octave ours; explicit
    choices stand."""
    from quadavoid.calib import Camera
    from quadavoid.recon.features import FeatureOptions

    K = np.array([[707.0, 0.0, 601.9], [0.0, 707.0, 183.1], [0.0, 0.0, 1.0]])
    wide, small = Camera(K, np.zeros(0), 1226, 370), Camera(K, np.zeros(4), 640, 480)
    lens = Camera(K, np.array([-0.2, 0.05, 0.0, 0.0]), 1226, 370)
    auto = SequenceOptions()
    assert auto.features.first_octave is None and auto.refine_distortion is None
    r = auto.resolved(wide)
    assert (r.features.first_octave, r.pycolmap_first_octave, r.refine_distortion) == (0, 0, True)
    r = auto.resolved(small)
    assert (r.features.first_octave, r.pycolmap_first_octave, r.refine_distortion) == (-1, -1, True)
    assert auto.resolved(lens).refine_distortion is False
    assert SequenceOptions(refine_intrinsics=True).resolved(wide).refine_distortion is False
    fixed = SequenceOptions(
        features=FeatureOptions(first_octave=-1), refine_distortion=False, pycolmap_first_octave=0
    ).resolved(wide)
    assert (fixed.features.first_octave, fixed.pycolmap_first_octave) == (-1, 0)
    assert fixed.refine_distortion is False
    assert SequenceOptions(refine_distortion=True).resolved(lens).refine_distortion is True


def test_lens_shift_measures_the_distortion_over_the_frame():
    """The largest displacement a lens gives a point of the frame (at a corner for radial
    distortion: f k1 r³ for k1 alone) and whether it folds the frame."""
    K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])
    shift, unfolded = sfm.lens_shift_px(K, np.zeros(4), 640, 480)
    assert shift < 1e-9 and unfolded
    r = np.hypot(319.5, 239.5) / 500.0  # the corners' normalized radius
    shift, unfolded = sfm.lens_shift_px(K, np.array([-0.05, 0.0, 0.0, 0.0]), 640, 480)
    assert unfolded and shift == pytest.approx(500.0 * 0.05 * r**3, rel=1e-9)
    # k1 = -1.5: r (1 + k1 r²) turns back before the corners (at r = 0.47)
    assert sfm.lens_shift_px(K, np.array([-1.5, 0.0, 0.0, 0.0]), 640, 480)[1] is False


@pytest.mark.slow
def test_a_refined_lens_past_the_limit_is_refused(tmp_path, monkeypatch):
    """The k1 = −0.05 corridor's lens moves its corners by 22 px; with the limit at 1 % of
    the diagonal (8 px) every refinement is refused: the segment keeps the calibration's lens,
    says why, and still registers every frame."""
    scene, _ = _corridor_through_a_lens(tmp_path)
    monkeypatch.setattr(sfm, "_LENS_MAX_SHIFT", 0.01)
    doc = reconstruct_sequence_model(scene).to_dict()
    assert doc["registered"] == 16 and len(doc["segments"]) == 1
    assert doc["refined_distortion"] is None and doc["distortion_shift_px"] is None
    assert "px from where the calibration's lens does (limit 8)" in doc["lens_refused"]
    assert doc["segments"][0]["lens_refused"] == doc["lens_refused"]


@pytest.mark.slow
def test_pycolmap_mapper_refines_the_same_lens_terms(tmp_path):
    """The reference run with refine_distortion: an OPENCV camera from zero distortion whose
    k1, k2, p1, p2 COLMAP refines, focal length and principal point (COLMAP's pixels) held.
    On the k1 = −0.05 corridor it finds k1 ≈ −0.041 (measured; ours −0.052)."""
    from quadavoid.recon.colmap_mapper import run_incremental_mapper

    scene, cam = _corridor_through_a_lens(tmp_path)
    plain = scene.camera
    paths = [f.path for f in scene.frames]
    run = run_incremental_mapper(paths, plain, refine_distortion=True, workdir=tmp_path)
    assert len(run.T_world_from_cam) == 16
    colmap = run.reconstruction.cameras[1]
    assert colmap.model.name == "OPENCV"
    np.testing.assert_allclose(colmap.params[:4], [cam.fx, cam.fy, cam.cx + 0.5, cam.cy + 0.5])
    assert -0.06 < colmap.params[4] < -0.03
    fixed = run_incremental_mapper(paths, plain, workdir=tmp_path).reconstruction.cameras[1]
    assert fixed.model.name == "PINHOLE"
