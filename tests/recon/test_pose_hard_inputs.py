"""Hard two-view inputs with exact ground truth (datasets.ring): an untextured, a weakly
textured and a repetitively textured object on a ring of 16 views, wide baselines (30–60°), and
near-pure rotations. The bar: no pair reported "ok" is more than 5° wrong, and the reported σ
covers the true rotation error for the poses that have one."""

from __future__ import annotations

import numpy as np
import pytest

from quadavoid.datasets.ring import render_views, ring_poses, ring_world
from quadavoid.frames import look_at
from quadavoid.recon import reconstruct_sequence

MAX_OK_ERR_DEG = 5.0


def _pairs_on_ring(texture: str, views: int, gaps: tuple[int, ...]):
    world = ring_world(texture)
    poses = ring_poses(views)
    images = render_views(world, poses)
    pairs = sorted({tuple(sorted((i, (i + g) % views))) for g in gaps for i in range(views)})
    rep = reconstruct_sequence(
        lambda k: images[k],
        [f"view{k}" for k in range(views)],
        world.camera,
        pairs,
        T_world_from_cam=poses,
    )
    return rep.pairs


def _check(pairs):
    """No confident wrong answer; the ok poses' σ covers their errors (3σ), and the σ of the
    uncertain ones is not a false precision either (most errors within 3σ)."""
    ok = [(p.rot_err_deg, p.result.assessment.rot_sigma_deg) for p in pairs if p.result.ok]
    for err, _ in ok:
        assert err <= MAX_OK_ERR_DEG, [(p.i, p.j, p.rot_err_deg) for p in pairs if p.result.ok]
    if len(ok) >= 5:
        err, sig = np.array(ok).T
        assert np.mean(err <= 3 * sig) >= 0.9, ok
    with_sigma = [
        (p.rot_err_deg, p.result.assessment.rot_sigma_deg)
        for p in pairs
        if p.result.has_pose and p.result.assessment is not None
    ]
    if len(with_sigma) >= 5:
        err, sig = np.array(with_sigma).T
        assert np.mean(err <= 3 * sig) >= 0.75, with_sigma
    return ok


@pytest.mark.slow
@pytest.mark.parametrize("texture", ["flat", "weak", "repetitive"])
def test_object_on_a_ring_of_16_views_is_never_confidently_wrong(texture):
    pairs = _pairs_on_ring(texture, 16, (1,))  # 16 pairs 22.5° apart
    assert len(pairs) == 16
    _check(pairs)
    # the inputs are hard: the pipeline does estimate poses on them, and some are far off
    # (measured: flat poses up to 14° wrong, repetitive up to 41°, weak up to 3.6°)
    errs = [p.rot_err_deg for p in pairs if p.result.has_pose]
    assert errs and max(errs) > 2.0


@pytest.mark.slow
@pytest.mark.parametrize("texture", ["textured", "weak"])
def test_wide_baselines_30_to_60_degrees_are_never_confidently_wrong(texture):
    pairs = _pairs_on_ring(texture, 24, (2, 3, 4))  # 72 pairs 30°, 45° and 60° apart
    _check(pairs)
    errs = [p.rot_err_deg for p in pairs if p.result.has_pose]
    assert max(errs) > MAX_OK_ERR_DEG  # poses 20–30° wrong exist (measured): none is ok


@pytest.mark.slow
def test_near_pure_rotation_fails_or_is_honest():
    world = ring_world("textured")
    base = np.array([1.6, 0.0, 1.0])
    motions = [(3, 0.0), (6, 0.0), (10, 0.0), (3, 0.005), (6, 0.01), (10, 0.02)]  # (°, m)
    poses = [look_at(base, base + np.array([-1.0, 0.0, -0.4]))]
    for pan_deg, shift_m in motions:
        a = np.radians(pan_deg)
        c = base + np.array([0.0, shift_m, 0.0])
        poses.append(look_at(c, c + np.array([-np.cos(a), -np.sin(a), -0.4])))
    poses = np.array(poses)
    images = render_views(world, poses)
    rep = reconstruct_sequence(
        lambda k: images[k],
        [f"view{k}" for k in range(len(poses))],
        world.camera,
        [(0, k) for k in range(1, len(poses))],
        T_world_from_cam=poses,
    )
    pure = rep.pairs[:3]
    # a pan without translation: the translation is unobservable, so no pose is returned
    assert all(p.result.status == "failed" and "rotation" in p.result.reason for p in pure)
    _check(rep.pairs)
    for p in rep.pairs:
        if p.result.ok:  # a pose used must have an honest direction too (a 1 cm baseline)
            a = p.result.assessment
            assert p.trans_dir_err_deg <= 3 * a.trans_dir_sigma_deg, (p.j, p.trans_dir_err_deg)
