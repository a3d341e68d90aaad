"""Flight output files: their names, the no-clobber check, and the trajectory CSV.

The writers of a whole flight (flight.json, the Fig. 10 plot, the rerun recording) are in
:mod:`quadavoid.sim.loop_output`. Everything is written atomically (temp file + rename,
:mod:`quadavoid.fileio`) and nothing is replaced without ``force``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from quadavoid.fileio import check_writable
from quadavoid.sim.scenario import FlightResult
from quadavoid.sim.simulate import AUX_NAMES, STATE_NAMES

FLIGHT_JSON = "flight.json"
TRAJECTORY_CSV = "trajectory.csv"
PLOT_PNG = "trajectory.png"


def output_paths(out_dir: Path, *, plot: bool, rerun_path: Path | None) -> list[Path]:
    paths = [out_dir / FLIGHT_JSON, out_dir / TRAJECTORY_CSV]
    if plot:
        paths.append(out_dir / PLOT_PNG)
    if rerun_path is not None:
        paths.append(Path(rerun_path))
    return paths


def check_outputs(out_dir: Path, *, plot: bool, rerun_path: Path | None, force: bool) -> None:
    """Fail before flying if any output exists and ``force`` is False."""
    for p in output_paths(Path(out_dir), plot=plot, rerun_path=rerun_path):
        check_writable(p, force=force)


# Column names of trajectory.csv: the state and the logged commands, each with its unit
# (m, m_s = m/s, rad, rad_s = rad/s, N, N_m = N·m, V; the waypoint index has none).
CSV_UNITS = {
    "x": "m", "y": "m", "z": "m", "vx": "m_s", "vy": "m_s", "vz": "m_s",
    "roll": "rad", "pitch": "rad", "yaw": "rad", "p": "rad_s", "q": "rad_s", "r": "rad_s",
    "omega1": "rad_s", "omega2": "rad_s", "omega3": "rad_s", "omega4": "rad_s",
    "U1": "N", "U2": "N_m", "U3": "N_m", "U4": "N_m",
    "V1": "V", "V2": "V", "V3": "V", "V4": "V",
    "roll_d": "rad", "pitch_d": "rad", "yaw_d": "rad", "z_ref": "m",
}  # fmt: skip
CSV_COLUMNS = (
    "t_s",
    "stage",
    *(f"{n}_{CSV_UNITS[n]}" if n in CSV_UNITS else n for n in (*STATE_NAMES, *AUX_NAMES)),
)

CSV_RATE_HZ = 100.0  # rows per simulated second in trajectory.csv (the log itself is 1 kHz)


def trajectory_csv(flight: FlightResult, rate_hz: float = CSV_RATE_HZ) -> str:
    """The log as CSV at ``rate_hz``: t, stage, the 16 states, the 13 logged commands, under
    the names of :data:`CSV_COLUMNS` (``t_s``, ``stage``, ``x_m``, …, ``waypoint``).

    The 1 kHz log of a 20 s flight is 8 MB of text; 100 Hz keeps every manoeuvre visible (the
    fastest closed-loop time constants are ~0.1 s) at a tenth of that. The last row is always
    kept, so the file ends where the flight ended.
    """
    every = max(1, round(1.0 / (rate_hz * flight.dt)))
    rows = np.arange(0, len(flight.t), every)
    if rows[-1] != len(flight.t) - 1:
        rows = np.append(rows, len(flight.t) - 1)
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    table = np.column_stack([flight.t, flight.sim.state, flight.sim.aux])[rows]
    for stage, row in zip(flight.stage[rows], table, strict=True):
        values = ",".join(f"{v:.9g}" for v in row[1:])
        buf.write(f"{row[0]:.6f},{stage},{values}\n")
    return buf.getvalue()
