"""phri_analysis: offline analysis of physical human-robot interaction recordings.

Data flow: files --io--> Recording --preprocess--> TrialSignals --estimation-->
Estimate --report--> figures, HTML, JSON (see docs/ARCHITECTURE.md).
"""

from importlib.metadata import PackageNotFoundError, version

from phri_analysis.config import TrialConfig, load_config, paper_setup
from phri_analysis.dynamics import (
    InertialParameters,
    check_consistency,
    inertial_from_theta,
    regressor,
    theta_from_inertial,
)
from phri_analysis.errors import PhriError
from phri_analysis.recording import Recording, Stream

try:
    __version__ = version("phri")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0"

__all__ = [
    "InertialParameters",
    "PhriError",
    "Recording",
    "Stream",
    "TrialConfig",
    "__version__",
    "check_consistency",
    "inertial_from_theta",
    "load_config",
    "paper_setup",
    "regressor",
    "theta_from_inertial",
]
