"""plugdem: an open DEM toolkit to model, calibrate and study vegetable plug seedlings.

Everything is in SI units (m, kg, s, N, Pa).
"""

import os
from importlib.metadata import PackageNotFoundError, version

# numba's TBB layer (picked up from a system libtbb) was measured to spin and hang at
# interpreter exit on this class of machine; prefer OpenMP, then numba's own workqueue.
os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp workqueue tbb")
# OpenMP threads that spin while waiting were measured 100x slower per step when the
# cores are shared with other busy processes (each parallel region waits for a time
# slice); sleeping waiters cost a few microseconds per region on an idle machine.
# Set OMP_WAIT_POLICY=ACTIVE for peak speed on a dedicated machine.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
import numba  # noqa: E402

if "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ or os.environ[
        "NUMBA_THREADING_LAYER_PRIORITY"] == "omp workqueue tbb":
    # numba may have been imported before plugdem: set the parsed config too (it is read
    # when the first parallel kernel launches its threads)
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]

from plugdem import _kernel_cache  # noqa: E402

_kernel_cache.refresh()

try:
    __version__ = version("plugdem")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

from plugdem.engine.simulation import Simulation  # noqa: E402
from plugdem.materials import BondSpec, ContactOptions, Interaction, Material  # noqa: E402

__all__ = ["Material", "Interaction", "BondSpec", "ContactOptions", "Simulation", "__version__"]
