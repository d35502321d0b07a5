"""From a measured ground test to an orbit prediction.

- :mod:`~zerog.testdata.readers`: test logs in (CSV, LabVIEW TDMS, ROS 2 bags), checked and on one time base;
"""

from .readers import ColumnMap, Log, read_csv, read_log, read_rosbag, read_tdms, write_csv

__all__ = ["ColumnMap", "Log", "read_csv", "read_log", "read_rosbag", "read_tdms", "write_csv"]
