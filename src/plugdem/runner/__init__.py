"""Execution of campaign runs: run keys, the SQLite results store, executors.

``plugdem.calibration`` decides *which* runs a campaign needs; this package executes
them (in this process, a local process pool or a Dask cluster), records each one before
and after it runs, and skips runs already finished, so a campaign can be stopped and
resumed at any point.
"""

from plugdem.runner.executors import (
    DaskExecutor,
    Executor,
    LocalExecutor,
    RunOutcome,
    RunSpec,
    SerialExecutor,
    default_layout,
    execute_run,
)
from plugdem.runner.keys import canonical_json, derive_seed, run_key, settings_hash
from plugdem.runner.runner import ExperimentConfig, PlannedRun, Runner
from plugdem.runner.store import STORE_NAME, RunRecord, Store

__all__ = [
    "STORE_NAME", "DaskExecutor", "Executor", "ExperimentConfig", "LocalExecutor",
    "PlannedRun", "RunOutcome", "RunRecord", "RunSpec", "Runner", "SerialExecutor", "Store",
    "canonical_json", "default_layout", "derive_seed", "execute_run", "run_key",
    "settings_hash",
]
