"""trip_exp: a reproduction harness for McMahon et al., "Multi-Modal Trip Hazard Affordance
Detection On Construction Sites" (IEEE RA-L 2017)."""

import os

# MLflow's usage telemetry phones home from a thread that also sets and unsets an environment
# variable; with many clients that raced `requests` reading the environment and lost runs
# (KeyError '_MLFLOW_TELEMETRY_SESSION_ID' in the load benchmark). Nothing here may reach the
# network at run time anyway. Set before MLflow is imported; an explicit setting wins.
os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

# The kernels' SIMD level (trip_exp/kernels.py: AVX2 unless TRIP_EXP_KERNELS=native), pinned
# here because numpy, OpenCV and torch read it when they load.
from . import kernels  # noqa: E402

kernels.pin()

__version__ = "0.1.0"
