"""kfjax: differentiable inertial-navigation calibration in JAX.

The pipeline runs in float64.  kfjax does not flip ``jax_enable_x64`` at import; public navigation
entry points raise :class:`PrecisionError` when handed float32 (or when x64 is off).  The CLI
enables x64 itself.

Subjects (one private module each, public names re-exported here):

- ``earth``, ``rotation``, ``units``: WGS-84, rotations and Euler conventions, unit converters;
- strapdown navigation: :func:`navigate`, :class:`NavState`, :class:`StrapdownConfig`;
- data: :class:`ImuLog`, :func:`load_log` (the one validated loading path), :func:`save_log`,
  importers, :func:`validate_log`;
- the simulator: :class:`ImuErrorModel`, ``simulate_*``;
- Allan variance: :func:`allan_deviation`, :func:`analyse_log`, :func:`fit_noise_terms`;
- alignment and two-position calibration: :func:`coarse_align`, :func:`fine_align_log`,
  :func:`calibrate_analytic`, :func:`calibrate_kf`, the filter :func:`kalman_filter`;
- the KF-based loss: :func:`loss` (F, m), :func:`residual_vector`, :func:`build_loss_data`;
- minimising it: :func:`minimise_loss` (the paper's AdaGrad-FD, AdaGrad, gradient descent, line
  search, BFGS, Gauss-Newton, Levenberg-Marquardt, the regularised ``map`` fit), the Table 3 and
  held-out studies :func:`table3_study`, :func:`holdout_study`.
"""

from importlib.metadata import PackageNotFoundError, version

from . import _earth as earth
from . import _rotation as rotation
from . import _units as units
from ._align import coarse_align as coarse_align
from ._align import coarse_align_log as coarse_align_log
from ._align import fine_align_log as fine_align_log
from ._allan import allan_deviation as allan_deviation
from ._allan import analyse_log as analyse_log
from ._allan import fit_noise_terms as fit_noise_terms
from ._allan import noise_for_kf as noise_for_kf
from ._compile_cache import enable_compile_cache as enable_compile_cache
from ._data import ImuLog as ImuLog
from ._data import Segment as Segment
from ._data import Truth as Truth
from ._errors import ConfigError as ConfigError
from ._errors import DataError as DataError
from ._errors import FormatError as FormatError
from ._errors import KfjaxError as KfjaxError
from ._errors import NumericalError as NumericalError
from ._errors import PrecisionError as PrecisionError
from ._importers import import_csv as import_csv
from ._importers import import_psins as import_psins
from ._io import load_log as load_log
from ._io import save_log as save_log
from ._kalman import CalData as CalData
from ._kalman import KalmanConfig as KalmanConfig
from ._kalman import KalmanNoise as KalmanNoise
from ._kalman import kalman_filter as kalman_filter
from ._kf_noise import kalman_noise_for as kalman_noise_for
from ._loss import LossConfig as LossConfig
from ._loss import LossData as LossData
from ._loss import LossParams as LossParams
from ._loss import build_loss_data as build_loss_data
from ._loss import loss as loss
from ._loss import residual_vector as residual_vector
from ._loss import residuals as residuals
from ._optimise import METHODS as OPTIMISER_METHODS
from ._optimise import TERMINATION as TERMINATION
from ._optimise import OptimiseResult as OptimiseResult
from ._optimise import calibrated_x as calibrated_x
from ._optimise import jacobian_diagnostics as jacobian_diagnostics
from ._optimise import minimise_loss as minimise_loss
from ._optimise.plot import plot_optimisation as plot_optimisation
from ._navigation import BiasCompensation as BiasCompensation
from ._navigation import navigate_log as navigate_log
from ._scan import checkpointed_scan as checkpointed_scan
from ._simulate import ImuErrorModel as ImuErrorModel
from ._simulate import simulate_paper as simulate_paper
from ._simulate import simulate_psins_two_position as simulate_psins_two_position
from ._simulate import simulate_static as simulate_static
from ._simulate import simulate_two_position as simulate_two_position
from ._study import PAPER_TABLE3 as PAPER_TABLE3
from ._study import QUICK_SCALE as QUICK_SCALE
from ._study import FULL_SCALE as FULL_SCALE
from ._study import study_noise as study_noise
from ._study import holdout_study as holdout_study
from ._study import noise_learning_study as noise_learning_study
from ._study import simulate_study_data as simulate_study_data
from ._study import table3_study as table3_study
from ._strapdown import NavHistory as NavHistory
from ._strapdown import NavState as NavState
from ._strapdown import StrapdownConfig as StrapdownConfig
from ._strapdown import horizontal_rmse_m as horizontal_rmse_m
from ._strapdown import navigate as navigate
from ._strapdown import static_state as static_state
from ._two_position import calibrate_analytic as calibrate_analytic
from ._two_position import calibrate_kf as calibrate_kf
from ._consistency import Consistency as Consistency
from ._kf_noise import choose_kalman_noise as choose_kalman_noise
from ._kf_noise import white_noise_at_rate as white_noise_at_rate
from ._validate import validate_log as validate_log

# robust reading, inspection, static segments and white noise from the data (issue 8, items 5-6)
from ._errors import KfjaxWarning as KfjaxWarning
from ._inspect import format_report as format_report
from ._inspect import inspect_log as inspect_log
from ._mcap import McapScan as McapScan
from ._mcap import RecoveryWarning as RecoveryWarning
from ._mcap import scan_mcap as scan_mcap
from ._static_detect import StaticSegment as StaticSegment
from ._static_detect import detect_static_segments as detect_static_segments
from ._static_detect import white_noise_estimate as white_noise_estimate

# importers and exporters for other tools (CSV, NumPy .npz, ROS 2 sensor_msgs/msg/Imu MCAP)
from ._exporters import export_csv as export_csv
from ._exporters import export_npz as export_npz
from ._importers import import_npz as import_npz
from ._ros2 import export_ros2 as export_ros2
from ._ros2 import import_ros2 as import_ros2

# Real data: the shipped data sets (kfjax.datasets), imucal's Ferraris sessions, multi-position
# calibration from static poses, and the Allan helpers the notebooks use.
from . import datasets as datasets
from ._allan import format_fit_table as format_fit_table
from ._allan import plot_allan as plot_allan
from ._imucal import import_imucal as import_imucal
from ._multi_position import MultiPositionResult as MultiPositionResult
from ._multi_position import calibrate_multi_position as calibrate_multi_position
from ._simulate import paper_error_model as paper_error_model

# Sweeps of F (vmap in chunks, sharded over a 1-D device mesh) and the KF Monte-Carlo (issue 9.4)
from ._montecarlo import MonteCarloResult as MonteCarloResult
from ._montecarlo import montecarlo_kf as montecarlo_kf
from ._sweep import batched_map as batched_map
from ._sweep import bias_grid as bias_grid
from ._sweep import stack_loss_data as stack_loss_data
from ._sweep import stack_trees as stack_trees
from ._sweep import sweep_loss as sweep_loss

# Moving-vehicle validation (issue 10): trajectories, the paper's field drives (Table 4), navigation
# against a reference, the field study (Tables 5-9)
from ._field_study import PAPER_TABLES as PAPER_FIELD_TABLES
from ._field_study import field_study as field_study
from ._reference import Reference as Reference
from ._reference import reference_errors as reference_errors
from ._reference import reference_from_log as reference_from_log
from ._simulate import MotionProfile as MotionProfile
from ._simulate import MotionSegment as MotionSegment
from ._simulate import field_profile as field_profile
from ._simulate import imu_log_from_trajectory as imu_log_from_trajectory
from ._simulate import inverse_strapdown as inverse_strapdown
from ._simulate import simulate_field as simulate_field
from ._simulate import trajectory_from_profile as trajectory_from_profile

# benchmarks (issue 9): the plain linear KF core (given Phi_k, Q_k, z_k, R_k; H selects velocity),
# what benchmarks/run.py times against filterpy and dynamax on the calibration pass's model
from ._kalman import linear_filter as linear_filter

# ``from kfjax.units import DEG`` / ``import kfjax.earth`` work as a user expects (the three
# subject modules are attributes bound to private modules; register them under public names too)
import sys as _sys

for _name, _mod in (("earth", earth), ("rotation", rotation), ("units", units)):
    _sys.modules.setdefault(f"{__name__}.{_name}", _mod)
del _sys, _name, _mod

try:
    __version__ = version("kfjax")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"
