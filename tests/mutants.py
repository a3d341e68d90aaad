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
    python tests/mutants.py --baseline             # first check the selections pass unmutated

The default selection: every mutant of the table, each against its own tests (the ``tests``
column of ``--list``: the independent-reference tests of its equation first, then its package's
folder), in one process (``-n 0``, so ``-x`` stops at the first failure) and, through the
pyproject's ``-m 'not slow'``, without the tests marked slow. Mutants run one after another.
A full default run takes about 20 minutes on a quiet 2-core machine (a killed mutant 5–35 s,
most of it numba recompiling a mutated kernel).

Exit status: 0 every selected mutant killed; 1 at least one survived (listed at the end);
2 an entry's old text no longer occurs exactly once in its file (nothing is run; the entries are
listed), the baseline fails, or a run broke (timeout, no tests collected).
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
    "tests/sim/test_equations.py",
    "tests/sim/test_physics.py",
    "tests/sim/test_control.py",
    "tests/sim/test_ivp.py",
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
LOOP = (
    "tests/sim/test_controllers.py",
    "tests/sim/test_loop.py",
    "tests/sim/test_features.py",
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
ZONE = "avoidance/zone.py"
FRAMES_PY = "frames.py"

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
    Mutant(
        "eq9_jr_gyro_q_row",
        "Eq. 9: the q̇ row's J_r term with the wrong sign (ṗ row kept)",
        ((KERNELS, "- jr * p * omega_r) / iy", "+ jr * p * omega_r) / iy"),),
        SIM,
    ),
    Mutant(
        "eq9_inertia_coupling_r",
        "Eq. 9: ṙ row's pq(I_x − I_y) coupling written pq(I_y − I_x)",
        ((KERNELS, "p * q * (ix - iy)", "p * q * (iy - ix)"),),
        SIM,
    ),
    Mutant(
        "eq9_pitch_torque_rotors",
        "Eq. 9: pitch torque l·b(ω3² − ω1²) with the rotors swapped",
        ((KERNELS, "arm * b * (s3 - s1)", "arm * b * (s1 - s3)"),),
        SIM,
    ),
    Mutant(
        "eq9_thrust_x_sign",
        "Eq. 9: ẍ's (CφCψSθ + SφSψ) written (CφCψSθ − SφSψ)",
        ((KERNELS, "(cphi * cpsi * sth + sphi * spsi)", "(cphi * cpsi * sth - sphi * spsi)"),),
        SIM,
    ),
    Mutant(
        "eq9_yaw_l_everywhere",
        "Eq. 9 (erratum 8): the paper's l in U4, in the plant and the splitter alike",
        (
            (KERNELS, "+ d * (s1 + s3 - s2 - s4)", "+ arm * d * (s1 + s3 - s2 - s4)"),
            (
                KERNELS,
                "yaw = min(max(u[3] / (4.0 * d), lo), hi)",
                "yaw = min(max(u[3] / (4.0 * d * P[P_L]), lo), hi)",
            ),
            (KERNELS, "u_ach[3] = 4.0 * d * yaw", "u_ach[3] = 4.0 * d * P[P_L] * yaw"),
        ),
        SIM,
    ),
    Mutant(
        "motor_back_emf_sign",
        "motor: K(V + Kω)/R (back-EMF sign)",
        ((KERNELS, "kk * (volt[j] - kk * w) / res", "kk * (volt[j] + kk * w) / res"),),
        SIM,
    ),
    Mutant(
        "motor_inverse_drops_drag",
        "motor inverse: V = Kω (the R·d·ω²/K load term skipped)",
        ((KERNELS, "v = kk * wc + P[P_R] * P[P_D] * wc * wc / kk + P", "v = kk * wc + P"),),
        SIM,
    ),
    Mutant(
        "eq10_no_tilt_compensation",
        "Eq. 10: U1 without the 1/(cosθ·cosφ)",
        ((KERNELS, "+ g) / (cphi * cth)", "+ g)"),),
        SIM,
    ),
    Mutant(
        "eq10_roll_d_sign",
        "Eq. 10: roll K_d(φ̇ − φ̇_d) (D term sign)",
        (
            (
                KERNELS,
                "G[G_ROLL + 2] * (phi_r_dot - phi_dot)",
                "G[G_ROLL + 2] * (phi_dot - phi_r_dot)",
            ),
        ),
        SIM,
    ),
    Mutant(
        "eq10_roll_uses_pitch_gains",
        "Eq. 10: U2 with the θ row of Table 1 (swapped index)",
        (
            (
                KERNELS,
                "u[1] = G[G_ROLL] * e_phi + G[G_ROLL + 1] * c[1] + G[G_ROLL + 2]",
                "u[1] = G[G_PITCH] * e_phi + G[G_PITCH + 1] * c[1] + G[G_PITCH + 2]",
            ),
        ),
        SIM,
    ),
    Mutant(
        "outer_roll_sign",
        "outer loop: φ_d = atan(+a_l·cosθ_d/g) (lateral sign)",
        (
            (
                KERNELS,
                "phi_d = math.atan(-a_l * math.cos(th_d) / g)",
                "phi_d = math.atan(a_l * math.cos(th_d) / g)",
            ),
        ),
        SIM,
    ),
    Mutant(
        "heading_mode_skips_mount",
        "heading loop: cruise along body x, not the optical axis (mount yaw skipped)",
        ((KERNELS, "heading = heading_from_yaw(psi)\n", "heading = psi\n"),),
        SIM,
    ),
    Mutant(
        "table1_ki_z",
        "Table 1: K_iz 10 → 1",
        ((PARAMS, "AxisGains(25.0, 10.0, 30.0, 0.1)", "AxisGains(25.0, 1.0, 30.0, 0.1)"),),
        SIM,
    ),
    Mutant(
        "table1_kd_yaw",
        "Table 1: K_dψ 15 → 1.5",
        ((PARAMS, "AxisGains(20.0, 0.1, 15.0, 0.5)", "AxisGains(20.0, 0.1, 1.5, 0.5)"),),
        SIM,
    ),
    Mutant(
        "table3_inertia_x",
        "Table 3: I_x 0.0217 → 0.0271",
        ((PARAMS, "(0.0217, 0.022, 0.0397)", "(0.0271, 0.022, 0.0397)"),),
        SIM,
    ),
    Mutant(
        "motor_kv",
        "motor: 380 → 830 rpm/V",
        ((PARAMS, "60.0 / (2.0 * math.pi * 380.0)", "60.0 / (2.0 * math.pi * 830.0)"),),
        SIM,
    ),
    Mutant(
        "motor_resistance",
        "motor: R 0.17 → 0.71 Ω",
        ((PARAMS, "R: float = 0.17", "R: float = 0.71"),),
        SIM,
    ),
    Mutant(
        "limiter_vmax",
        "limiter: V_max 14.8 → 11.1 V (3S)",
        ((PARAMS, "V_max: float = 14.8", "V_max: float = 11.1"),),
        SIM,
    ),
    Mutant(
        "eq10_d_on_body_rates",
        "Eq. 10: K_d terms on p, q, r instead of the Euler rates of Eq. 7",
        (
            (
                KERNELS,
                "phi_dot, th_dot, psi_dot = euler_rates(sphi, cphi, sth, cth, x[9], x[10], x[11])",
                "phi_dot, th_dot, psi_dot = x[9], x[10], x[11]",
            ),
        ),
        SIM,
    ),
    Mutant(
        "eq10_yaw_error_unwrapped",
        "Eq. 10: e_ψ = ψ_r − ψ not wrapped (the long way round)",
        ((KERNELS, "e_psi = wrap_angle(c[8] - psi)", "e_psi = c[8] - psi"),),
        SIM,
    ),
    Mutant(
        "pack_inertia_reversed",
        "Table 3 packed as diag(I_z, I_y, I_x) (swapped index)",
        ((PARAMS, "p[P_IX : P_IX + 3] = quad.inertia", "p[P_IX : P_IX + 3] = quad.inertia[::-1]"),),
        SIM,
    ),
    Mutant(
        "pack_drag_swapped",
        "erratum 6 at the kernels: f_d and f_dm packed into each other's rows",
        (
            (
                PARAMS,
                "p[P_FD : P_FD + 3] = quad.drag_trans\n    p[P_FDM : P_FDM + 3] = quad.drag_rot",
                "p[P_FD : P_FD + 3] = quad.drag_rot\n    p[P_FDM : P_FDM + 3] = quad.drag_trans",
            ),
        ),
        SIM,
    ),
    Mutant(
        "pack_kp_kd_swapped",
        "Table 1 packed as (K_d, K_i, K_p)",
        (
            (
                PARAMS,
                "axis.kp, axis.ki, axis.kd, axis.i_limit",
                "axis.kd, axis.ki, axis.kp, axis.i_limit",
            ),
        ),
        SIM,
    ),
    Mutant(
        "pack_roll_pitch_rows_swapped",
        "Table 1: φ and θ rows given to each other's channel",
        (
            (
                PARAMS,
                "(G_ROLL, gains.roll),\n        (G_PITCH, gains.pitch),",
                "(G_ROLL, gains.pitch),\n        (G_PITCH, gains.roll),",
            ),
        ),
        SIM,
    ),
    # --- Eq. 7 ---------------------------------------------------------------------------------
    Mutant(
        "eq7_theta_rate_sign",
        "Eq. 7: θ̇ = cosφ·q + sinφ·r (sign of the r term)",
        ((KERNELS, "        cphi * q - sphi * r,\n", "        cphi * q + sphi * r,\n"),),
        SIM,
    ),
    Mutant(
        "eq7_phi_rate_sign",
        "Eq. 7: φ̇ = p − sinφ·tanθ·q + … (sign of the q term)",
        (
            (
                KERNELS,
                "p + sphi * tth * q + cphi * tth * r,",
                "p - sphi * tth * q + cphi * tth * r,",
            ),
        ),
        SIM,
    ),
    Mutant(
        "eq7_psi_rate_swap",
        "Eq. 7: ψ̇ = (cosφ·q + sinφ·r)/cosθ (sin and cos swapped)",
        (
            (
                KERNELS,
                "(sphi * q + cphi * r) / cth,",
                "(cphi * q + sphi * r) / cth,",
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
    Mutant(
        "table2_lba_far",
        "Table 2: LBA / far cell GR → BR",
        ((MEMBERSHIP, '"LBA": ("GR", "GR", "GR"),', '"LBA": ("GR", "GR", "BR"),'),),
        AVOID,
    ),
    Mutant(
        "table2_ra_near",
        "Table 2: RA / near cell BR → GR",
        ((MEMBERSHIP, '"RA": ("BR", "R", "LR"),', '"RA": ("GR", "R", "LR"),'),),
        AVOID,
    ),
    Mutant(
        "table2_zero_minus_zero",
        "Table 2: Zero− / zero cell BR → R",
        ((MEMBERSHIP, '"Zero-": ("GR", "BR", "R"),', '"Zero-": ("GR", "R", "R"),'),),
        AVOID,
    ),
    Mutant(
        "table2_mirror_gr_bl",
        "left turn: GR mirrored to BL and BR to GL",
        ((MEMBERSHIP, '"GR": "GL", "BR": "BL"', '"GR": "BL", "BR": "GL"'),),
        AVOID,
    ),
    Mutant(
        "membership_near_foot",
        "distance set 'near' ends at 6 m instead of 5 m",
        ((MEMBERSHIP, '"near": (0.0, 0.0, 5.0),', '"near": (0.0, 0.0, 6.0),'),),
        AVOID,
    ),
    Mutant(
        "membership_zero_plus_foot",
        "θ set Zero+ ends at 30° instead of 45°",
        ((MEMBERSHIP, '"Zero+": (0.0, 0.0, 45.0),', '"Zero+": (0.0, 0.0, 30.0),'),),
        AVOID,
    ),
    Mutant(
        "membership_lr_peak",
        "heading set LR peaks at −15° instead of −10°",
        ((MEMBERSHIP, '"LR": (-25.0, -10.0, 0.0),', '"LR": (-25.0, -15.0, 0.0),'),),
        AVOID,
    ),
    Mutant(
        "fig4_alpha_tie_right",
        "Fig. 4 rule 1: a tie α1 = α2 turns right",
        (
            (
                ZONE,
                'turn="right" if alpha1 > alpha2 else "left"',
                'turn="right" if alpha1 >= alpha2 else "left"',
            ),
        ),
        AVOID,
    ),
    Mutant(
        "fig4_alpha2_sign",
        "Fig. 4: α2 taken as C's signed bearing (not measured to the right)",
        (
            (
                ZONE,
                "float(bearing[i_a]), float(-bearing[i_c])",
                "float(bearing[i_a]), float(bearing[i_c])",
            ),
        ),
        AVOID,
    ),
    Mutant(
        "fig4_b_farthest",
        "Fig. 4: B the farthest keypoint instead of the nearest",
        ((ZONE, "i_b = int(np.argmin(dist))", "i_b = int(np.argmax(dist))"),),
        AVOID,
    ),
    Mutant(
        "corridor_left_is_right",
        "corridor frame: 'left' of R→T pointing right",
        ((ZONE, "left = np.array([-u[1], u[0]])", "left = np.array([u[1], -u[0]])"),),
        AVOID,
    ),
    Mutant(
        "command_change_sign",
        "heading command: bearing − Δψ (sign of the fuzzy output)",
        (
            (
                "avoidance/controller.py",
                "wrap_angle(bearing + change), zone)",
                "wrap_angle(bearing - change), zone)",
            ),
        ),
        AVOID,
    ),
    Mutant(
        "fuzzy_and_product",
        "fuzzy AND as the product instead of Mamdani's min",
        (("avoidance/_kernel.py", "w = min(mua[i], mud[j])", "w = mua[i] * mud[j]"),),
        AVOID,
    ),
    Mutant(
        "fuzzy_overlap_counted_twice",
        "aggregation: the overlap of neighbouring clipped sets not subtracted (sum, not max)",
        (
            (
                "avoidance/_kernel.py",
                "area -= ao\n                moment -= mo",
                "area -= 0.0 * ao\n                moment -= 0.0 * mo",
            ),
        ),
        AVOID,
    ),
    Mutant(
        "fuzzy_right_triangle_moment",
        "centroid: the falling corner's centroid at 2/3 instead of 1/3 of its base",
        (
            (
                "avoidance/_kernel.py",
                "a3 * (xr + (q - xr) / 3.0)",
                "a3 * (xr + 2.0 * (q - xr) / 3.0)",
            ),
        ),
        AVOID,
    ),
    Mutant(
        "mirror_theta_not_negated",
        "left turn: the θ sets copied, not mirrored (θ → −θ)",
        (
            (
                MEMBERSHIP,
                "sets = tuple((n, (-c, -b, -a_)) for n, (a_, b, c) in a.sets)",
                "sets = tuple((n, (a_, b, c)) for n, (a_, b, c) in a.sets)",
            ),
        ),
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
    Mutant(
        "eq6_product_order",
        "Eq. 6: R_mount·R(φ, θ, ψ) instead of R(φ, θ, ψ)·R_mount",
        (
            (
                FRAMES_PY,
                "rotation_from_euler(att[..., 0], att[..., 1], att[..., 2]) @ R_BODY_FROM_CAM",
                "R_BODY_FROM_CAM @ rotation_from_euler(att[..., 0], att[..., 1], att[..., 2])",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "eq6_roll_yaw_swapped",
        "Eq. 6: attitude read as (ψ, θ, φ) (swapped indices)",
        (
            (
                FRAMES_PY,
                "rotation_from_euler(att[..., 0], att[..., 1], att[..., 2])",
                "rotation_from_euler(att[..., 2], att[..., 1], att[..., 0])",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "eq6_position_subtracted",
        "Eq. 6: − [x_b, y_b, z_b] instead of +",
        (
            (
                FRAMES_PY,
                "return pts @ base_from_cam(attitude).T + pos",
                "return pts @ base_from_cam(attitude).T - pos",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "world_from_cam_transposed",
        "camera pose: T_world_from_body·R_mountᵀ",
        (
            (
                FRAMES_PY,
                "T[..., :3, :3] = T[..., :3, :3] @ R_BODY_FROM_CAM",
                "T[..., :3, :3] = T[..., :3, :3] @ R_BODY_FROM_CAM.T",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "optical_axis_yaw_sign",
        "optical-axis yaw −45° (the mount's sign lost in the derived constant)",
        (
            (
                FRAMES_PY,
                "math.atan2(R_BODY_FROM_CAM[1, 2], R_BODY_FROM_CAM[0, 2])",
                "math.atan2(-R_BODY_FROM_CAM[1, 2], R_BODY_FROM_CAM[0, 2])",
            ),
        ),
        FRAMES,
    ),
    Mutant(
        "loop_zone_heading_is_yaw",
        "closed loop: the zone told the yaw ψ as the direction of travel (mount yaw skipped)",
        (
            (
                "sim/controllers.py",
                "points, position, heading_from_yaw(state[8]), self.goal",
                "points, position, state[8], self.goal",
            ),
        ),
        LOOP,
    ),
    Mutant(
        "in_view_rotation_transposed",
        "camera view: world points rotated by R_cwᵀ (a transposed rotation)",
        (
            (
                "sim/vision.py",
                "pc = points @ T_cw[:3, :3].T + T_cw[:3, 3]",
                "pc = points @ T_cw[:3, :3] + T_cw[:3, 3]",
            ),
        ),
        LOOP,
    ),
    Mutant(
        "kernel_heading_twin_sign",
        "the kernels' heading_from_yaw: ψ − 45° (the jitted twin's sign)",
        (
            (
                KERNELS,
                "return wrap_angle(psi + OPTICAL_AXIS_YAW_RAD)",
                "return wrap_angle(psi - OPTICAL_AXIS_YAW_RAD)",
            ),
        ),
        SIM,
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
                "rows.append([x[:, k] * M[..., 2, j] - M[..., k, j] for j in range(4)])",
                "rows.append([x[:, k] * M[..., 2, j] - M[..., 1 - k, j] for j in range(4)])",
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
    Mutant(
        "hartley_no_centring",
        "Hartley normalisation scales but does not move the centroid to 0",
        (
            (
                "recon/epipolar.py",
                "T[..., :2, 2] = -scale[..., None] * centroid",
                "T[..., :2, 2] = 0.0 * centroid",
            ),
        ),
        RECON,
    ),
    Mutant(
        "hartley_denormalise_transposed",
        "eight-point: F = T2·F̂·T1 instead of T2ᵀ·F̂·T1",
        (
            (
                "recon/epipolar.py",
                "F = np.swapaxes(T2, -1, -2) @ F_normed @ T1  # de-normalize",
                "F = T2 @ F_normed @ T1  # de-normalize",
            ),
        ),
        RECON,
    ),
    Mutant(
        "eight_point_no_rank2",
        "eight-point: the rank-2 constraint skipped",
        (("recon/epipolar.py", "S[..., 2] = 0.0  # rank 2", "S[..., 2] = S[..., 2]  # rank 2"),),
        RECON,
    ),
    Mutant(
        "cheirality_camera1_only",
        "cheirality: only camera 1's depth checked",
        (("recon/pose.py", "front = (z1 > 0) & (z2 > 0)", "front = z1 > 0"),),
        RECON,
    ),
    Mutant(
        "depth_cam2_t_sign",
        "cheirality: z2 = r3·X − t_z",
        (("recon/pose.py", "+ t[..., None, 2]\n", "- t[..., None, 2]\n"),),
        RECON,
    ),
    Mutant(
        "eq4_rhs_sign",
        "Eq. 4: right-hand side u·m34 − m14 (sign)",
        (
            (
                "recon/pose.py",
                "g = [-dot(i, 3) for i in range(3)]",
                "g = [dot(i, 3) for i in range(3)]",
            ),
        ),
        RECON,
    ),
    Mutant(
        "eq4_views_swapped",
        "Eq. 4: camera 1's rows with camera 2's pixels and vice versa",
        (
            (
                "recon/pose.py",
                "for M, x in ((M1, x1), (M2, x2)):",
                "for M, x in ((M1, x2), (M2, x1)):",
            ),
        ),
        RECON,
    ),
    Mutant(
        "eq1_rotation_transposed",
        "Eq. 1: M = K[Rᵀ | t]",
        (
            (
                "recon/pose.py",
                "Rt = np.concatenate([R, np.asarray(t)",
                "Rt = np.concatenate([np.swapaxes(R, -1, -2), np.asarray(t)",
            ),
        ),
        RECON,
    ),
    Mutant(
        "svd_t_sign_missing",
        "E decomposition: −u3 candidates dropped (t always +u3)",
        (
            (
                "recon/pose.py",
                "t = np.stack([u3, -u3, u3, -u3], axis=-2)",
                "t = np.stack([u3, u3, u3, u3], axis=-2)",
            ),
        ),
        RECON,
    ),
    Mutant(
        "ray_angle_not_turned",
        "the observed ray angle: camera 2's ray compared in its own frame (R not applied)",
        (
            (
                "recon/pose.py",
                "b2 = np.c_[x2, np.ones(len(x2))] @ Kinv.T @ R  # camera 2's rays",
                "b2 = np.c_[x2, np.ones(len(x2))] @ Kinv.T  # camera 2's rays",
            ),
        ),
        RECON,
    ),
    Mutant(
        "points_vision_angle_at_point_only",
        "points vision: the ray angle taken at Eq. 4's point only, not as observed",
        (("sim/vision.py", "ray_angles(cam.K, R21, x1, x2),", "np.inf,"),),
        ("tests/sim/test_loop.py", "tests/sim"),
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
