"""Files and terminal output: atomic writes, trajectory streams and their one reader, a run folder's other
files read back (:mod:`.run_folder`), progress bars."""
from .files import parquet_available, signals_deferred, write_bytes, write_csv, write_json, write_text
from .progress import Progress
from .trajectories import (TRAJECTORY_COLUMNS, TrajectoryWriter, iter_trajectory_columns, read_trajectories,
                           trajectory_files)

__all__ = ["parquet_available", "signals_deferred", "write_bytes", "write_csv", "write_json", "write_text", "Progress",
           "TRAJECTORY_COLUMNS", "TrajectoryWriter", "iter_trajectory_columns", "read_trajectories",
           "trajectory_files"]
