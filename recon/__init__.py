"""Two-view reconstruction (the paper's section 2): SIFT matches -> normalized eight-point F/E in
RANSAC -> R, t by SVD of E -> Eq. 4 linear triangulation -> Eq. 6 base-frame points.

The library works on images and a :class:`quadavoid.calib.Camera`; it never prints or exits.
"""

from quadavoid.frames import (
    R_BODY_FROM_CAM,
    base_from_cam,
    points_in_base_from_cam,
    rotation_from_euler,
)
from quadavoid.recon.epipolar import (
    EightPointEstimator,
    HomographyEstimator,
    essential_from_fundamental,
    essential_from_pose,
    fundamental_eight_point,
    fundamental_from_essential,
    hartley_normalization,
    homography_four_point,
    project_to_essential,
    sampson_error_sq,
)
from quadavoid.recon.errors import ReconstructionError
from quadavoid.recon.features import (
    FeatureOptions,
    Features,
    MatchOptions,
    extract_features,
    match_features,
)
from quadavoid.recon.metrics import rotation_error_deg, translation_direction_error_deg
from quadavoid.recon.pose import (
    motions_from_essential,
    pose_from_essential,
    projection_from_KRt,
    refine_relative_pose,
    triangulate_linear,
)
from quadavoid.recon.ransac import RansacOptions, RansacReport, num_trials_required, ransac
from quadavoid.recon.sequence import (
    PairReport,
    SequenceReport,
    frame_pairs,
    reconstruct_sequence,
)
from quadavoid.recon.twoview import (
    TwoViewOptions,
    TwoViewResult,
    estimate_two_view,
    reconstruct_pair,
)

__all__ = [
    "R_BODY_FROM_CAM",
    "EightPointEstimator",
    "FeatureOptions",
    "Features",
    "HomographyEstimator",
    "MatchOptions",
    "PairReport",
    "RansacOptions",
    "RansacReport",
    "ReconstructionError",
    "SequenceReport",
    "TwoViewOptions",
    "TwoViewResult",
    "base_from_cam",
    "essential_from_fundamental",
    "essential_from_pose",
    "estimate_two_view",
    "extract_features",
    "frame_pairs",
    "fundamental_eight_point",
    "fundamental_from_essential",
    "hartley_normalization",
    "homography_four_point",
    "match_features",
    "motions_from_essential",
    "num_trials_required",
    "points_in_base_from_cam",
    "pose_from_essential",
    "project_to_essential",
    "projection_from_KRt",
    "ransac",
    "reconstruct_pair",
    "reconstruct_sequence",
    "refine_relative_pose",
    "rotation_error_deg",
    "rotation_from_euler",
    "sampson_error_sq",
    "translation_direction_error_deg",
    "triangulate_linear",
]
