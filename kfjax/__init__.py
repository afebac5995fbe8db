"""kfjax: differentiable inertial-navigation calibration in JAX.

The pipeline runs in float64.  kfjax does not flip ``jax_enable_x64`` at import; public navigation
entry points raise :class:`PrecisionError` when handed float32 (or when x64 is off).  The CLI
enables x64 itself.

Subpackages by subject, each importing only those before it (public names re-exported here;
``tests/test_layout.py`` checks the direction): ``core`` (errors, units, rotation, earth, scans)
-> ``io`` (logs, formats, validation) -> ``sim`` (the simulator) -> ``noise`` (Allan, static
stretches, inspection) -> ``nav`` (strapdown, preintegration) -> ``filter`` (the calibration KF,
alignment, two- and multi-position calibration) ->
``objective`` (the loss F) -> ``optimise`` (its minimisers) -> ``studies`` (Table 3, sweeps,
Monte-Carlo, field study) -> the shipped data sets (``datasets``) -> the CLI (``kfjax.cli``).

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

# ``from kfjax.units import DEG`` / ``import kfjax.earth`` work as a user expects (the three
# subject modules are attributes bound to private modules; register them under public names too)
import sys as _sys
from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

# First, before anything of jax runs: each scan loop compiled as one kernel on the CPU (importing
# the module sets the XLA option when it still can: kfjax.core.whole_loop)
import kfjax.core.whole_loop as _whole_loop

# Real data: the shipped data sets (kfjax.datasets), imucal's Ferraris sessions, multi-position
# calibration from static poses, and the Allan helpers the notebooks use.
from kfjax import datasets as datasets
from kfjax.core import earth as earth
from kfjax.core import rotation as rotation
from kfjax.core import units as units
from kfjax.core.compile_cache import enable_compile_cache as enable_compile_cache
from kfjax.core.errors import ConfigError as ConfigError
from kfjax.core.errors import DataError as DataError
from kfjax.core.errors import FormatError as FormatError
from kfjax.core.errors import KfjaxError as KfjaxError

# robust reading, inspection, static segments and white noise from the data
from kfjax.core.errors import KfjaxWarning as KfjaxWarning
from kfjax.core.errors import NumericalError as NumericalError
from kfjax.core.errors import PrecisionError as PrecisionError
from kfjax.core.scan import checkpointed_scan as checkpointed_scan
from kfjax.filter.align import coarse_align as coarse_align
from kfjax.filter.align import coarse_align_log as coarse_align_log
from kfjax.filter.align import fine_align_log as fine_align_log
from kfjax.filter.consistency import Consistency as Consistency
from kfjax.filter.kalman import CalData as CalData
from kfjax.filter.kalman import KalmanConfig as KalmanConfig
from kfjax.filter.kalman import KalmanNoise as KalmanNoise
from kfjax.filter.kalman import kalman_filter as kalman_filter

# benchmarks: the plain linear KF core (given Phi_k, Q_k, z_k, R_k; H selects velocity),
# what benchmarks/run.py times against filterpy and dynamax on the calibration pass's model
from kfjax.filter.kalman import linear_filter as linear_filter
from kfjax.filter.kf_noise import choose_kalman_noise as choose_kalman_noise
from kfjax.filter.kf_noise import kalman_noise_for as kalman_noise_for
from kfjax.filter.kf_noise import white_noise_at_rate as white_noise_at_rate
from kfjax.filter.multi_position import MultiPositionResult as MultiPositionResult
from kfjax.filter.multi_position import calibrate_multi_position as calibrate_multi_position
from kfjax.filter.navigation import BiasCompensation as BiasCompensation
from kfjax.filter.navigation import navigate_log as navigate_log
from kfjax.filter.two_position import calibrate_analytic as calibrate_analytic
from kfjax.filter.two_position import calibrate_kf as calibrate_kf
from kfjax.io.data import ImuLog as ImuLog
from kfjax.io.data import Segment as Segment
from kfjax.io.data import Truth as Truth

# importers and exporters for other tools (CSV, NumPy .npz, ROS 2 sensor_msgs/msg/Imu MCAP)
from kfjax.io.exporters import export_csv as export_csv
from kfjax.io.exporters import export_npz as export_npz
from kfjax.io.importers import import_csv as import_csv
from kfjax.io.importers import import_npz as import_npz
from kfjax.io.importers import import_psins as import_psins
from kfjax.io.imucal import import_imucal as import_imucal
from kfjax.io.load import load_log as load_log
from kfjax.io.load import save_log as save_log
from kfjax.io.mcap import RecoveryWarning as RecoveryWarning
from kfjax.io.mcap_scan import McapScan as McapScan
from kfjax.io.mcap_scan import scan_mcap as scan_mcap
from kfjax.io.ros2 import export_ros2 as export_ros2
from kfjax.io.ros2 import import_ros2 as import_ros2
from kfjax.io.validate import validate_log as validate_log
from kfjax.nav.reference import Reference as Reference
from kfjax.nav.reference import reference_errors as reference_errors
from kfjax.nav.reference import reference_from_log as reference_from_log
from kfjax.nav.strapdown import NavHistory as NavHistory
from kfjax.nav.strapdown import NavState as NavState
from kfjax.nav.strapdown import StrapdownConfig as StrapdownConfig
from kfjax.nav.strapdown import horizontal_rmse_m as horizontal_rmse_m
from kfjax.nav.strapdown import navigate as navigate
from kfjax.nav.strapdown import static_state as static_state
from kfjax.noise.allan import allan_deviation as allan_deviation
from kfjax.noise.allan import fit_noise_terms as fit_noise_terms
from kfjax.noise.imu_noise import analyse_log as analyse_log
from kfjax.noise.imu_noise import format_fit_table as format_fit_table
from kfjax.noise.imu_noise import noise_for_kf as noise_for_kf
from kfjax.noise.imu_noise import plot_allan as plot_allan
from kfjax.noise.inspect import format_report as format_report
from kfjax.noise.inspect import inspect_log as inspect_log
from kfjax.noise.static_detect import StaticSegment as StaticSegment
from kfjax.noise.static_detect import detect_static_segments as detect_static_segments
from kfjax.noise.static_detect import white_noise_estimate as white_noise_estimate
from kfjax.objective.loss import LossConfig as LossConfig
from kfjax.objective.loss import LossData as LossData
from kfjax.objective.loss import LossParams as LossParams
from kfjax.objective.loss import build_loss_data as build_loss_data
from kfjax.objective.loss import loss as loss
from kfjax.objective.loss import residual_vector as residual_vector
from kfjax.objective.loss import residuals as residuals
from kfjax.optimise import METHODS as OPTIMISER_METHODS
from kfjax.optimise import TERMINATION as TERMINATION
from kfjax.optimise import OptimiseResult as OptimiseResult
from kfjax.optimise import calibrated_x as calibrated_x
from kfjax.optimise import jacobian_diagnostics as jacobian_diagnostics
from kfjax.optimise import minimise_loss as minimise_loss
from kfjax.optimise.plot import plot_optimisation as plot_optimisation
from kfjax.sim import ImuErrorModel as ImuErrorModel
from kfjax.sim import MotionProfile as MotionProfile
from kfjax.sim import MotionSegment as MotionSegment
from kfjax.sim import field_profile as field_profile
from kfjax.sim import imu_log_from_trajectory as imu_log_from_trajectory
from kfjax.sim import inverse_strapdown as inverse_strapdown
from kfjax.sim import paper_error_model as paper_error_model
from kfjax.sim import simulate_field as simulate_field
from kfjax.sim import simulate_paper as simulate_paper
from kfjax.sim import simulate_psins_two_position as simulate_psins_two_position
from kfjax.sim import simulate_static as simulate_static
from kfjax.sim import simulate_two_position as simulate_two_position
from kfjax.sim import trajectory_from_profile as trajectory_from_profile

# Moving-vehicle validation: trajectories, the paper's field drives (Table 4), navigation
# against a reference, the field study (Tables 5-9)
from kfjax.studies.field_study import PAPER_TABLES as PAPER_FIELD_TABLES
from kfjax.studies.field_study import field_study as field_study

# Sweeps of F (vmap in chunks, sharded over a 1-D device mesh) and the KF Monte-Carlo
from kfjax.studies.montecarlo import MonteCarloResult as MonteCarloResult
from kfjax.studies.montecarlo import montecarlo_kf as montecarlo_kf
from kfjax.studies.study import FULL_SCALE as FULL_SCALE
from kfjax.studies.study import PAPER_TABLE3 as PAPER_TABLE3
from kfjax.studies.study import QUICK_SCALE as QUICK_SCALE
from kfjax.studies.study import holdout_study as holdout_study
from kfjax.studies.study import noise_learning_study as noise_learning_study
from kfjax.studies.study import simulate_study_data as simulate_study_data
from kfjax.studies.study import study_noise as study_noise
from kfjax.studies.study import table3_study as table3_study
from kfjax.studies.sweep import batched_map as batched_map
from kfjax.studies.sweep import bias_grid as bias_grid
from kfjax.studies.sweep import stack_loss_data as stack_loss_data
from kfjax.studies.sweep import stack_trees as stack_trees
from kfjax.studies.sweep import sweep_loss as sweep_loss

for _name, _mod in (("earth", earth), ("rotation", rotation), ("units", units)):
    _sys.modules.setdefault(f"{__name__}.{_name}", _mod)
del _sys, _name, _mod, _whole_loop

try:
    __version__ = _version("kfjax")
except _PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

#: the public names (every re-export above; ``earth``, ``rotation``, ``units`` and ``datasets``
#: are modules)
__all__ = [
    "OPTIMISER_METHODS",
    "PAPER_FIELD_TABLES",
    "__version__",
    "BiasCompensation",
    "CalData",
    "ConfigError",
    "Consistency",
    "DataError",
    "FULL_SCALE",
    "FormatError",
    "ImuErrorModel",
    "ImuLog",
    "KalmanConfig",
    "KalmanNoise",
    "KfjaxError",
    "KfjaxWarning",
    "LossConfig",
    "LossData",
    "LossParams",
    "McapScan",
    "MonteCarloResult",
    "MotionProfile",
    "MotionSegment",
    "MultiPositionResult",
    "NavHistory",
    "NavState",
    "NumericalError",
    "OptimiseResult",
    "PAPER_TABLE3",
    "PrecisionError",
    "QUICK_SCALE",
    "RecoveryWarning",
    "Reference",
    "Segment",
    "StaticSegment",
    "StrapdownConfig",
    "TERMINATION",
    "Truth",
    "allan_deviation",
    "analyse_log",
    "batched_map",
    "bias_grid",
    "build_loss_data",
    "calibrate_analytic",
    "calibrate_kf",
    "calibrate_multi_position",
    "calibrated_x",
    "checkpointed_scan",
    "choose_kalman_noise",
    "coarse_align",
    "coarse_align_log",
    "datasets",
    "detect_static_segments",
    "earth",
    "enable_compile_cache",
    "export_csv",
    "export_npz",
    "export_ros2",
    "field_profile",
    "field_study",
    "fine_align_log",
    "fit_noise_terms",
    "format_fit_table",
    "format_report",
    "holdout_study",
    "horizontal_rmse_m",
    "import_csv",
    "import_imucal",
    "import_npz",
    "import_psins",
    "import_ros2",
    "imu_log_from_trajectory",
    "inspect_log",
    "inverse_strapdown",
    "jacobian_diagnostics",
    "kalman_filter",
    "kalman_noise_for",
    "linear_filter",
    "load_log",
    "loss",
    "minimise_loss",
    "montecarlo_kf",
    "navigate",
    "navigate_log",
    "noise_for_kf",
    "noise_learning_study",
    "paper_error_model",
    "plot_allan",
    "plot_optimisation",
    "reference_errors",
    "reference_from_log",
    "residual_vector",
    "residuals",
    "rotation",
    "save_log",
    "scan_mcap",
    "simulate_field",
    "simulate_paper",
    "simulate_psins_two_position",
    "simulate_static",
    "simulate_study_data",
    "simulate_two_position",
    "stack_loss_data",
    "stack_trees",
    "static_state",
    "study_noise",
    "sweep_loss",
    "table3_study",
    "trajectory_from_profile",
    "units",
    "validate_log",
    "white_noise_at_rate",
    "white_noise_estimate",
]
