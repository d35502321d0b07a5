"""From a measured ground test to an orbit prediction.

- :mod:`~zerog.testdata.readers`: test logs in (CSV, LabVIEW TDMS, ROS 2 bags), checked and on one time base;
- :mod:`~zerog.testdata.differentiation`: q̇, q̈ from measured angles (Savitzky–Golay), bandwidth stated;
"""

from .differentiation import Derivatives, differentiate
from .readers import ColumnMap, Log, read_csv, read_log, read_rosbag, read_tdms, write_csv

__all__ = ["Derivatives", "differentiate", "ColumnMap", "Log", "read_csv", "read_log", "read_rosbag", "read_tdms", "write_csv"]
