"""Plausible mistakes in the paper's equations, tables and frames, applied one at a time.

Each mutant is a set of exact text replacements in the package's source (an "old" text that must
occur exactly once in its file) and the tests that ought to catch it. For each mutant the script
copies the repository to a temporary folder, applies the edits there (the checkout is never
touched), puts the copy on PYTHONPATH through a ``quadavoid`` symlink, runs the named tests with
``-x -q -p no:cacheprovider`` and reports whether they failed (the mutant is *killed*) or passed
(it *survived*: no test pins that equation). An old text that is missing or ambiguous is an
error, not a pass: the code it targets has changed and the entry must be rewritten.

    python tests/mutants.py --list                 # the table
    python tests/mutants.py                        # every mutant (default test selection)
    python tests/mutants.py --only table2_la_zero  # one (repeat --only for more)
    python tests/mutants.py --slow                 # include the tests marked slow

Exit status: 0 all killed, 1 some survived, 2 a mutant does not apply or a run broke.
Not collected by pytest (no ``test_`` prefix).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    name: str
    what: str  # the mistake, in the paper's terms
    edits: tuple[tuple[str, str, str], ...]  # (file relative to the repo, exact old, new)
    tests: tuple[str, ...]  # pytest arguments: files, folders or node ids


# The most specific tests come first: with -x a killed mutant stops at its first failure. A
# folder stands for its test files (sorted) that were not named before it; the runner expands
# it, because pytest would fold a file named before its own folder back into folder order.
SIM = (
    "tests/sim/test_physics.py",
    "tests/sim/test_ivp.py",
    "tests/sim/test_control.py",
    "tests/sim/test_batch.py",
    "tests/sim",
)
AVOID = (
    "tests/avoidance/test_table2_paper.py",
    "tests/avoidance/test_fig4_handworked.py",
    "tests/avoidance/test_zone.py",
    "tests/avoidance",
)
FRAMES = (
    "tests/test_frames_handworked.py",
    "tests/test_frames.py",
    "tests/test_frames_eq6.py",
    "tests/recon",
    "tests/sim",
)
RECON = (
    "tests/recon/test_epipolar.py",
    "tests/recon/test_pose.py",
    "tests/recon/test_twoview.py",
    "tests/recon",
)
KERNELS = "sim/kernels.py"
PARAMS = "sim/params.py"
MEMBERSHIP = "avoidance/membership.py"

MUTANTS: tuple[Mutant, ...] = (
    # --- Eq. 9, rotation rows -----------------------------------------------------------------
    Mutant(
        "eq9_jr_gyro_both_signs",
        "Eq. 9: both rotor-inertia (J_r) gyroscopic terms with the wrong sign",
        (
            (KERNELS, "+ jr * q * omega_r) / ix", "- jr * q * omega_r) / ix"),
            (KERNELS, "- jr * p * omega_r) / iy", "+ jr * p * omega_r) / iy"),
        ),
        SIM,
    ),
    Mutant(
        "eq9_jr_gyro_p_row",
        "Eq. 9: the ṗ row's J_r term with the wrong sign (q̇ row kept)",
        ((KERNELS, "+ jr * q * omega_r) / ix", "- jr * q * omega_r) / ix"),),
        SIM,
    ),
    Mutant(
        "eq9_inertia_coupling_p",
        "Eq. 9: ṗ row's qr(I_y − I_z) coupling written qr(I_z − I_y)",
        ((KERNELS, "out[9] = (q * r * (iy - iz)", "out[9] = (q * r * (iz - iy)"),),
        SIM,
    ),
    Mutant(
        "eq9_roll_torque_rotors",
        "Eq. 9: roll torque l·b(ω4² − ω2²) with the rotors swapped",
        ((KERNELS, "arm * b * (s4 - s2)", "arm * b * (s2 - s4)"),),
        SIM,
    ),
    Mutant(
        "eq9_yaw_torque_sign",
        "Eq. 9: yaw torque d(ω1² + ω3² − ω2² − ω4²) with the wrong sign",
        ((KERNELS, "d * (s1 + s3 - s2 - s4)", "d * (s2 + s4 - s1 - s3)"),),
        SIM,
    ),
    Mutant(
        "eq9_yaw_torque_times_l",
        "Eq. 9 (erratum 8): the literal (l/I_z)·d·(…) yaw row, l kept",
        ((KERNELS, "+ d * (s1 + s3 - s2 - s4)", "+ arm * d * (s1 + s3 - s2 - s4)"),),
        SIM,
    ),
    Mutant(
        "eq9_rot_drag_sign",
        "Eq. 9: rotational drag −f_dmx·p with the wrong sign",
        ((KERNELS, "- P[P_FDM] * p", "+ P[P_FDM] * p"),),
        SIM,
    ),
    # --- Eq. 9, translation rows ---------------------------------------------------------------
    Mutant(
        "eq9_drag_x_sign",
        "Eq. 9: translational drag −f_dx·ẋ/m with the wrong sign",
        ((KERNELS, "- P[P_FD] * x[3] / m", "+ P[P_FD] * x[3] / m"),),
        SIM,
    ),
    Mutant(
        "eq9_thrust_y_sign",
        "Eq. 9: ÿ's (CφSψSθ − SφCψ) written (CφSψSθ + SφCψ)",
        ((KERNELS, "(cphi * spsi * sth - sphi * cpsi)", "(cphi * spsi * sth + sphi * cpsi)"),),
        SIM,
    ),
    Mutant(
        "eq9_gravity_sign",
        "Eq. 9: z̈ with + g",
        ((KERNELS, "- P[P_FD + 2] * x[5] / m - P[P_G]", "- P[P_FD + 2] * x[5] / m + P[P_G]"),),
        SIM,
    ),
    # --- Eq. 7 ---------------------------------------------------------------------------------
    Mutant(
        "eq7_theta_rate_sign",
        "Eq. 7: θ̇ = cosφ·q + sinφ·r (sign of the r term)",
        ((KERNELS, "out[7] = cphi * q - sphi * r", "out[7] = cphi * q + sphi * r"),),
        SIM,
    ),
    Mutant(
        "eq7_phi_rate_sign",
        "Eq. 7: φ̇ = p − sinφ·tanθ·q + … (sign of the q term)",
        ((KERNELS, "out[6] = p + sphi * tth * q", "out[6] = p - sphi * tth * q"),),
        SIM,
    ),
    Mutant(
        "eq7_psi_rate_swap",
        "Eq. 7: ψ̇ = (cosφ·q + sinφ·r)/cosθ (sin and cos swapped)",
        (
            (
                KERNELS,
                "out[8] = (sphi * q + cphi * r) / cth",
                "out[8] = (cphi * q + sphi * r) / cth",
            ),
        ),
        SIM,
    ),
    # --- the signal splitter (mixer) and the motors ---------------------------------------------
    Mutant(
        "mixer_roll_rotors_swapped",
        "splitter: roll differential sent to rotors 4 and 2 the wrong way round",
        (
            (
                KERNELS,
                "a2 = base - roll\n    a4 = base + roll",
                "a2 = base + roll\n    a4 = base - roll",
            ),
        ),
        SIM,
    ),
    Mutant(
        "mixer_pitch_rotors_swapped",
        "splitter: pitch differential sent to rotors 3 and 1 the wrong way round",
        (
            (
                KERNELS,
                "a1 = base - pitch\n    a3 = base + pitch",
                "a1 = base + pitch\n    a3 = base - pitch",
            ),
        ),
        SIM,
    ),
    Mutant(
        "mixer_yaw_sign",
        "splitter: yaw share added to rotors 2 and 4 instead of 1 and 3",
        (
            (
                KERNELS,
                "w2[0] = a1 + yaw\n    w2[1] = a2 - yaw\n    w2[2] = a3 + yaw\n"
                "    w2[3] = a4 - yaw",
                "w2[0] = a1 - yaw\n    w2[1] = a2 + yaw\n    w2[2] = a3 - yaw\n"
                "    w2[3] = a4 + yaw",
            ),
        ),
        SIM,
    ),
    Mutant(
        "motor_drag_sign",
        "motor: J_r ω̇ = K(V − Kω)/R + dω² (rotor drag torque sign)",
        ((KERNELS, "/ res - d * w * w) / jr", "/ res + d * w * w) / jr"),),
        SIM,
    ),
    # --- Eq. 10 and Table 1 ---------------------------------------------------------------------
    Mutant(
        "eq10_gravity_feedforward",
        "Eq. 10 (erratum 5): the printed '− g' in U1",
        ((KERNELS, "(zdot_d - x[5]) + g) / (cphi * cth)", "(zdot_d - x[5]) - g) / (cphi * cth)"),),
        SIM,
    ),
    Mutant(
        "table1_kd_z",
        "Table 1: K_dz 30 → 3",
        ((PARAMS, "AxisGains(25.0, 10.0, 30.0, 0.1)", "AxisGains(25.0, 10.0, 3.0, 0.1)"),),
        SIM,
    ),
    Mutant(
        "table1_kp_roll",
        "Table 1: K_pφ 8 → 6",
        ((PARAMS, "AxisGains(8.0, 0.02, 5.0, 0.5)", "AxisGains(6.0, 0.02, 5.0, 0.5)"),),
        SIM,
    ),
    Mutant(
        "table1_ki_pitch",
        "Table 1: K_iθ 0.1 → 1.0",
        ((PARAMS, "AxisGains(10.0, 0.1, 8.0, 0.5)", "AxisGains(10.0, 1.0, 8.0, 0.5)"),),
        SIM,
    ),
    Mutant(
        "table1_kp_yaw",
        "Table 1: K_pψ 20 → 2",
        ((PARAMS, "AxisGains(20.0, 0.1, 15.0, 0.5)", "AxisGains(2.0, 0.1, 15.0, 0.5)"),),
        SIM,
    ),
    # --- Table 3 --------------------------------------------------------------------------------
    Mutant(
        "table3_mass",
        "Table 3: m 1.017 → 1.071 kg",
        ((PARAMS, "m: float = 1.017", "m: float = 1.071"),),
        SIM,
    ),
    Mutant(
        "table3_thrust_coefficient",
        "Table 3: b 2.984e-5 → 2.894e-5",
        ((PARAMS, "b: float = 2.984e-5", "b: float = 2.894e-5"),),
        SIM,
    ),
    Mutant(
        "table3_drag_coefficient",
        "Table 3: d 3.232e-7 → 3.322e-7",
        ((PARAMS, "d: float = 3.232e-7", "d: float = 3.322e-7"),),
        SIM,
    ),
    Mutant(
        "table3_rotor_inertia",
        "Table 3: J_r 2.838e-5 → 2.388e-5",
        ((PARAMS, "J_r: float = 2.838e-5", "J_r: float = 2.388e-5"),),
        SIM,
    ),
    Mutant(
        "table3_arm",
        "Table 3: l 0.182 → 0.128 m",
        ((PARAMS, "l: float = 0.182", "l: float = 0.128"),),
        SIM,
    ),
    Mutant(
        "table3_inertia_z",
        "Table 3: I_z 0.0397 → 0.0379",
        ((PARAMS, "(0.0217, 0.022, 0.0397)", "(0.0217, 0.022, 0.0379)"),),
        SIM,
    ),
    Mutant(
        "table3_drag_reading_swapped",
        "Table 3 (erratum 6): translational and rotational drag read the other way",
        (
            (
                PARAMS,
                "drag_trans: tuple[float, float, float] = (0.032, 0.032, 0.048)",
                "drag_trans: tuple[float, float, float] = (5.537e-4, 5.567e-4, 6.354e-4)",
            ),
            (
                PARAMS,
                "drag_rot: tuple[float, float, float] = (5.537e-4, 5.567e-4, 6.354e-4)",
                "drag_rot: tuple[float, float, float] = (0.032, 0.032, 0.048)",
            ),
        ),
        SIM,
    ),
    # --- Table 2 and the membership functions ----------------------------------------------------
    Mutant(
        "table2_la_zero",
        "Table 2: LA / zero cell R → BR",
        ((MEMBERSHIP, '"LA": ("BR", "R", "LR"),', '"LA": ("BR", "BR", "LR"),'),),
        AVOID,
    ),
    Mutant(
        "table2_rba_zero",
        "Table 2: RBA / zero cell zero → LR",
        ((MEMBERSHIP, '"RBA": ("zero", "zero", "zero"),', '"RBA": ("zero", "LR", "zero"),'),),
        AVOID,
    ),
    Mutant(
        "table2_zero_plus_far",
        "Table 2: Zero+ / far cell R → LR",
        ((MEMBERSHIP, '"Zero+": ("GR", "BR", "R"),', '"Zero+": ("GR", "BR", "LR"),'),),
        AVOID,
    ),
    Mutant(
        "table2_mirror_r_ll",
        "left turn: R mirrored to LL (and LR to L)",
        ((MEMBERSHIP, '"R": "L", "LR": "LL"', '"R": "LL", "LR": "L"'),),
        AVOID,
    ),
    Mutant(
        "membership_zero_peak",
        "distance set 'zero' peaks at 6 m instead of 5 m",
        ((MEMBERSHIP, '"zero": (0.0, 5.0, 15.0),', '"zero": (0.0, 6.0, 15.0),'),),
        AVOID,
    ),
    Mutant(
        "membership_la_peak",
        "θ set LA peaks at −40° instead of −45°",
        ((MEMBERSHIP, '"LA": (-180.0, -45.0, 0.0),', '"LA": (-180.0, -40.0, 0.0),'),),
        AVOID,
    ),
    Mutant(
        "membership_br_peak",
        "heading set BR peaks at −40° instead of −45°",
        ((MEMBERSHIP, '"BR": (-90.0, -45.0, -25.0),', '"BR": (-90.0, -40.0, -25.0),'),),
        AVOID,
    ),
    # --- Fig. 4 ---------------------------------------------------------------------------------
    Mutant(
        "fig4_alpha_rule",
        "Fig. 4 rule 1: α1 > α2 turns left",
        (
            (
                "avoidance/zone.py",
                'turn="right" if alpha1 > alpha2 else "left"',
                'turn="right" if alpha1 < alpha2 else "left"',
            ),
        ),
        AVOID,
    ),
    Mutant(
        "fig4_theta_sign",
        "Fig. 4 rule 2: θ's sign flipped",
        (
            (
                "avoidance/zone.py",
                "return float(math.atan2(-cross, float(rb @ bt)))",
                "return float(math.atan2(cross, float(rb @ bt)))",
            ),
        ),
        AVOID,
    ),
    Mutant(
        "fig4_a_c_swapped",
        "Fig. 4: A and C swapped (leftmost ↔ rightmost)",
        (
            (
                "avoidance/zone.py",
                "i_a, i_c = int(np.argmax(bearing)), int(np.argmin(bearing))",
                "i_a, i_c = int(np.argmin(bearing)), int(np.argmax(bearing))",
            ),
        ),
        AVOID,
    ),
    # --- Eq. 6 and the frames -------------------------------------------------------------------
    Mutant(
        "eq6_rotation_transposed",
        "Eq. 6: points rotated by Rᵀ instead of R",
        (
            (
                "frames.py",
                "return pts @ base_from_cam(attitude).T + pos",
                "return pts @ base_from_cam(attitude) + pos",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "mount_transposed",
        "the mount rotation transposed (body→cam used as cam→body)",
        (
            (
                "frames.py",
                "R_BODY_FROM_CAM = rotation_from_euler(*MOUNT_EULER_RAD)\n",
                "R_BODY_FROM_CAM = rotation_from_euler(*MOUNT_EULER_RAD).T\n",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "mount_yaw_sign",
        "mount R(−π/2, 0, +π/4): optical axis 45° the other way",
        (
            (
                "frames.py",
                "MOUNT_EULER_RAD = (-0.5 * math.pi, 0.0, -0.25 * math.pi)",
                "MOUNT_EULER_RAD = (-0.5 * math.pi, 0.0, 0.25 * math.pi)",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "mount_roll_sign",
        "mount R(+π/2, 0, −π/4): image down becomes body +z",
        (
            (
                "frames.py",
                "MOUNT_EULER_RAD = (-0.5 * math.pi, 0.0, -0.25 * math.pi)",
                "MOUNT_EULER_RAD = (0.5 * math.pi, 0.0, -0.25 * math.pi)",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "euler_order",
        "R(φ, θ, ψ) with the pitch entry R[2,0] = +sinθ",
        (("frames.py", "R[..., 2, 0] = -st", "R[..., 2, 0] = st"),),
        FRAMES,
    ),
    # --- recon: Eq. 2, Hartley, E, cheirality, Eq. 4 --------------------------------------------
    Mutant(
        "hartley_skipped",
        "eight-point algorithm without Hartley's normalisation (identity similarity)",
        (
            (
                "recon/epipolar.py",
                "scale = np.sqrt(2.0) / np.maximum(dist, 1e-300)",
                "scale = np.ones_like(dist)",
            ),
            (
                "recon/epipolar.py",
                "T[..., :2, 2] = -scale[..., None] * centroid",
                "T[..., :2, 2] = 0.0 * centroid",
            ),
        ),
        RECON,
    ),
    Mutant(
        "eq2_k22_zero",
        "Eq. 2 (erratum 1): K[2,2] = 0 as printed, accepted by the camera check",
        (
            ("calib/camera.py", " or not np.isclose(K[2, 2], 1.0):", ":"),
            (
                "datasets/world.py",
                '[0.0, c["fy"], c["cy"]], [0.0, 0.0, 1.0]]),',
                '[0.0, c["fy"], c["cy"]], [0.0, 0.0, 0.0]]),',
            ),
        ),
        ("tests/calib", "tests/datasets", "tests/recon"),
    ),
    Mutant(
        "essential_from_f_no_transpose",
        "E = K2·F·K1 instead of K2ᵀ·F·K1",
        (
            (
                "recon/epipolar.py",
                "project_to_essential(np.swapaxes(K2, -1, -2) @ F @ K1)",
                "project_to_essential(K2 @ F @ K1)",
            ),
        ),
        RECON,
    ),
    Mutant(
        "cheirality_sign",
        "cheirality: keep the candidate with points behind camera 2",
        (("recon/pose.py", "front = (z1 > 0) & (z2 > 0)", "front = (z1 > 0) & (z2 < 0)"),),
        RECON,
    ),
    Mutant(
        "eq4_row_swap",
        "Eq. 4: u paired with m2 and v with m1",
        (
            (
                "recon/pose.py",
                "rows.append(x[:, k, None] * M[..., 2, :] - M[..., k, :])",
                "rows.append(x[:, k, None] * M[..., 2, :] - M[..., 1 - k, :])",
            ),
        ),
        RECON,
    ),
    Mutant(
        "svd_w_transposed_only",
        "E decomposition: both candidates use W (no Wᵀ)",
        (("recon/pose.py", "Rb = U @ _W.T @ Vt", "Rb = U @ _W @ Vt"),),
        RECON,
    ),
)


# ---------------------------------------------------------------------------------------------


class NotApplicable(Exception):
    pass


def check_applies(m: Mutant, root: Path) -> None:
    """Raise NotApplicable unless every old text occurs exactly once in its file."""
    problems = []
    for rel, old, _ in m.edits:
        path = root / rel
        if not path.is_file():
            problems.append(f"{rel}: file not found")
            continue
        n = path.read_text(encoding="utf-8").count(old)
        if n != 1:
            what = "not found" if n == 0 else f"found {n} times"
            problems.append(f"{rel}: old text {what}: {old!r}")
    if problems:
        raise NotApplicable(f"{m.name}: " + "; ".join(problems))


def apply(m: Mutant, root: Path) -> None:
    check_applies(m, root)
    for rel, old, new in m.edits:
        path = root / rel
        path.write_text(path.read_text(encoding="utf-8").replace(old, new, 1), encoding="utf-8")


def copy_repo(dest: Path) -> Path:
    """Copy the checkout (without .git) to ``dest/repo`` and link ``dest/pk/quadavoid`` to it.

    ``copy2`` keeps modification times, so numba's on-disk caches of untouched modules (in
    their ``__pycache__``) stay valid in the copy; a mutated file gets a new time and is
    recompiled."""
    repo = dest / "repo"
    shutil.copytree(
        REPO, repo, ignore=shutil.ignore_patterns(".git", ".pytest_cache", ".venv"), symlinks=True
    )
    (dest / "pk").mkdir()
    (dest / "pk" / "quadavoid").symlink_to(repo, target_is_directory=True)
    return repo


def run_tests(m: Mutant, tmp: Path, repo: Path, slow: bool, timeout: float) -> tuple[int, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tmp / "pk")
    data = REPO.parent / "shared" / "datasets"
    if "QUADAVOID_DATA" not in env and data.is_dir():
        env["QUADAVOID_DATA"] = str(data)  # the copy has no ../shared beside it
    cmd = [sys.executable, "-m", "pytest", *expand(m.tests, repo), "-x", "-q"]
    cmd += ["-p", "no:cacheprovider"]
    cmd += ["-n", "0"] if _has_xdist() else []  # one process: -x stops at the first failure
    if slow:
        cmd += ["-m", "slow or not slow"]
    try:
        proc = subprocess.run(
            cmd, cwd=repo, env=env, capture_output=True, text=True, timeout=timeout, check=False
        )
    except subprocess.TimeoutExpired:
        return -1, f"timed out after {timeout:.0f} s"
    lines = (proc.stdout + proc.stderr).strip().splitlines()
    failed = [ln for ln in lines if ln.startswith(("FAILED", "ERROR"))]
    return proc.returncode, (failed[0] if failed else (lines[-1] if lines else ""))


def expand(tests: tuple[str, ...], repo: Path) -> list[str]:
    """Test arguments in the order given, each folder replaced by its test files not yet named
    (a missing path stays as it is, so pytest reports it)."""
    out: list[str] = []
    for arg in tests:
        path = repo / arg
        if path.is_dir():
            files = sorted(p.relative_to(repo).as_posix() for p in path.rglob("test_*.py"))
            out += [f for f in files if f not in out]
        elif arg not in out:
            out.append(arg)
    return out


def _has_xdist() -> bool:
    try:
        import xdist  # noqa: F401
    except ImportError:
        return False
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="NAME",
        help="run this mutant only (repeatable)",
    )
    parser.add_argument("--list", action="store_true", help="print the table and exit")
    parser.add_argument("--slow", action="store_true", help="include tests marked slow")
    parser.add_argument(
        "--baseline",
        action="store_true",
        help="first run each test selection on the unmutated copy",
    )
    parser.add_argument("--keep", action="store_true", help="keep the temporary copies")
    parser.add_argument(
        "--tests",
        nargs="+",
        metavar="PATH",
        help="run these tests for every selected mutant instead of its own",
    )
    parser.add_argument("--timeout", type=float, default=1800.0, help="per mutant, seconds")
    args = parser.parse_args(argv)

    known = {m.name: m for m in MUTANTS}
    unknown = [n for n in args.only if n not in known]
    if unknown:
        parser.error(f"unknown mutant(s) {', '.join(unknown)}; --list shows the names")
    selected = [known[n] for n in args.only] if args.only else list(MUTANTS)
    if args.tests:
        selected = [Mutant(m.name, m.what, m.edits, tuple(args.tests)) for m in selected]

    if args.list:
        for m in selected:
            files = ", ".join(sorted({rel for rel, _, _ in m.edits}))
            print(f"{m.name:32s} {files:28s} {m.what}  [{' '.join(m.tests)}]")
        return 0

    # Every old text is checked against the checkout before anything runs.
    broken = []
    for m in selected:
        try:
            check_applies(m, REPO)
        except NotApplicable as exc:
            broken.append(str(exc))
    if broken:
        print(
            "mutants that no longer apply (their code changed; rewrite the entries):",
            file=sys.stderr,
        )
        for b in broken:
            print(f"  {b}", file=sys.stderr)
        return 2

    status = 0
    if args.baseline:
        for tests in dict.fromkeys(m.tests for m in selected):
            with tempfile.TemporaryDirectory(prefix="qa-baseline-") as tmpdir:
                tmp = Path(tmpdir)
                repo = copy_repo(tmp)
                probe = Mutant("baseline", "unmutated", (), tests)
                code, line = run_tests(probe, tmp, repo, args.slow, args.timeout)
            ok = code == 0
            print(
                f"{'baseline ok' if ok else 'BASELINE FAILS':16s} {' '.join(tests)}  {line}",
                flush=True,
            )
            if not ok:
                print(
                    "the unmutated code fails these tests: every mutant would look killed",
                    file=sys.stderr,
                )
                return 2

    survivors = []
    for m in selected:
        tmp = Path(tempfile.mkdtemp(prefix=f"qa-mutant-{m.name}-"))
        try:
            repo = copy_repo(tmp)
            apply(m, repo)
            t0 = time.monotonic()
            code, line = run_tests(m, tmp, repo, args.slow, args.timeout)
            took = time.monotonic() - t0
        finally:
            if not args.keep:
                shutil.rmtree(tmp, ignore_errors=True)
        if code == 0:
            verdict = "SURVIVED"
            survivors.append(m.name)
            status = max(status, 1)
        elif code in (1, 2):  # test failures, or an error while collecting (import broke)
            verdict = "killed"
        else:  # 5 no tests, 4 usage, -1 timeout, …: the run itself is broken
            verdict = f"RUN ERROR {code}"
            status = 2
        print(f"{verdict:14s} {m.name:32s} {took:6.0f} s  {line}", flush=True)

    print(
        f"\n{len(selected) - len(survivors)} of {len(selected)} killed; survivors: "
        f"{', '.join(survivors) if survivors else 'none'}"
    )
    return status


if __name__ == "__main__":
    sys.exit(main())
