"""IMU simulator (NumPy, float64, reproducible by seed).

- :mod:`._error_model`: the IMU error model (:class:`ImuErrorModel`, Allan-variance helpers);
- :mod:`._static`: static-base and turntable calibration scenarios (``simulate_paper`` ...);
- :mod:`._schemes`: rotation schemes (multi-position and turntable sequences) as data, simulated
  exactly (:func:`simulate_scheme`, :func:`scheme`, :func:`load_scheme`, :data:`SCHEMES`);
- :mod:`._trajectory`: moving-vehicle motion profiles, their true trajectory and the ideal IMU by
  inverse strapdown; :mod:`._field`: the field scenarios shaped like the paper's Table 4.

Every name that was importable from the former single module ``kfjax.sim`` is re-exported
here (private helpers included, for the tests that use them).
"""

from kfjax.sim._error_model import (  # noqa: F401
    _AXIS_TERMS,
    _GL_NODES,
    _GL_WEIGHTS,
    _MISALIGNMENT_TERMS,
    _N_STREAMS,
    _SI_FACTOR,
    _SIGNED_TERMS,
    ALLAN_FIT_KEYS,
    FLICKER_FLOOR,
    ImuErrorModel,
    _error_terms,
    _quantize,
    _seed_sequence,
    analytic_allan_deviation,
    bias_instability_components,
    gauss_markov_allan_variance,
    quantum_from_quantization,
)
from kfjax.sim._field import (  # noqa: F401
    FIELD_SCENARIOS,
    PAPER_TABLE4,
    Leg,
    field_profile,
    schedule_profile,
    simulate_field,
)
from kfjax.sim._schemes import (  # noqa: F401
    SCHEMES,
    RotationScheme,
    RotationStep,
    euler_deg_from_dcm,
    load_scheme,
    scheme,
    simulate_scheme,
)
from kfjax.sim._static import (  # noqa: F401
    _BIAS_STREAM,
    _CAL_STREAM,
    _NAV_STREAM,
    PAPER_ACCEL_BIAS_SIGMA_UG,
    PAPER_ARW_DEG_PER_SQRT_H,
    PAPER_GYRO_BIAS_SIGMA_DEG_PER_H,
    PAPER_NAVIGATION_S,
    PAPER_ROTATION_S,
    PAPER_SITE,
    PAPER_VRW_UG_PER_SQRT_HZ,
    PSINS_ACCEL_BIAS_SIGMA_UG,
    PSINS_ARW_DEG_PER_SQRT_H,
    PSINS_GYRO_BIAS_SIGMA_DEG_PER_H,
    PSINS_INITIAL_ATTITUDE_ERROR_DEG,
    PSINS_SITE,
    PSINS_VELOCITY_NOISE_M_PER_S,
    PSINS_VRW_UG_PER_SQRT_HZ,
    _check_angles,
    _check_rate,
    _check_site,
    _draw_biases,
    _euler_deg,
    _generate,
    _model_with_drawn_biases,
    _n_samples,
    _parse_axis,
    _scenario_streams,
    _x64,
    navigation_grade_error_model,
    paper_error_model,
    psins_error_model,
    simulate_paper,
    simulate_psins_two_position,
    simulate_static,
    simulate_two_position,
    smooth_rotation_angle,
)
from kfjax.sim._trajectory import (  # noqa: F401
    MotionProfile,
    MotionSegment,
    TrueTrajectory,
    imu_log_from_trajectory,
    inverse_strapdown,
    trajectory_from_profile,
)

__all__ = [
    "ImuErrorModel",
    "analytic_allan_deviation",
    "gauss_markov_allan_variance",
    "bias_instability_components",
    "navigation_grade_error_model",
    "paper_error_model",
    "psins_error_model",
    "simulate_static",
    "simulate_two_position",
    "simulate_paper",
    "simulate_psins_two_position",
    "smooth_rotation_angle",
    "quantum_from_quantization",
    "MotionProfile",
    "MotionSegment",
    "TrueTrajectory",
    "trajectory_from_profile",
    "inverse_strapdown",
    "imu_log_from_trajectory",
    "field_profile",
    "simulate_field",
    "FIELD_SCENARIOS",
    "PAPER_TABLE4",
    "RotationScheme",
    "RotationStep",
    "SCHEMES",
    "scheme",
    "load_scheme",
    "simulate_scheme",
]
