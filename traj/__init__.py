"""Desired trajectories and the traj.tra file (Section 5.1, Rpl.c).

>>> from traj import sine, circle
>>> sine(0.8, 0.2, 0.8, 0.2).points       # Download_sin()'s nPts
2499
"""

from nsklab.traj.generators import FILE_ROWS, FIRMWARE_ROWS, TS, Trajectory, TrajectoryError, circle, sine
from nsklab.traj.tra import (
    LabFileError,
    as_loaded,
    cover_points,
    load_rows,
    parse_tra,
    points_beside,
    read_tra,
    tra_text,
    write_tra,
)

__all__ = [
    "FILE_ROWS",
    "FIRMWARE_ROWS",
    "TS",
    "LabFileError",
    "Trajectory",
    "TrajectoryError",
    "as_loaded",
    "circle",
    "load_rows",
    "parse_tra",
    "cover_points",
    "points_beside",
    "read_tra",
    "sine",
    "tra_text",
    "write_tra",
]
