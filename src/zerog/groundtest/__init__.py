"""From a measured ground test to an orbit prediction.

- :mod:`~zerog.groundtest.readers`: test logs in (CSV, LabVIEW TDMS, ROS 2 bags), checked and on one time base;
- :mod:`~zerog.groundtest.differentiation`: q̇, q̈ from measured angles (Savitzky–Golay), bandwidth stated;
- :mod:`~zerog.groundtest.identification`: the rig's and joints' parameters by weighted least squares;
- :mod:`~zerog.groundtest.prediction`: orbit torques from the test with their band; ground residuals; :func:`analyse`;
- :mod:`~zerog.groundtest.excitation`: Fourier-series excitation design;
- :mod:`~zerog.groundtest.outputs`: summary.json, CSV and figures of an analysis.

>>> import zerog.groundtest as gt
>>> gt.ColumnMap.default(2).text()
't=t_s[s], q1=q1_rad[rad], q2=q2_rad[rad], tau1=tau1_Nm[N*m], tau2=tau2_Nm[N*m]'
"""

from .differentiation import Derivatives, differentiate
from .excitation import Excitation, FourierTrajectory, design_excitation, regressor_condition, write_excitation
from .identification import Identification, Parameter, RigDesign, identify, regressor
from .outputs import summary, write_analysis
from .prediction import Analysis, GroundComparison, OrbitPrediction, analyse, compare_ground, predict_orbit
from .readers import ColumnMap, Log, read_csv, read_log, read_rosbag, read_tdms, write_csv

__all__ = ["Derivatives", "differentiate", "Excitation", "FourierTrajectory", "design_excitation",
           "regressor_condition", "write_excitation", "Identification", "Parameter", "RigDesign", "identify",
           "regressor", "summary", "write_analysis", "Analysis", "GroundComparison", "OrbitPrediction", "analyse",
           "compare_ground", "predict_orbit", "ColumnMap", "Log", "read_csv", "read_log", "read_rosbag", "read_tdms",
           "write_csv"]
