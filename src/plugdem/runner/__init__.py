"""Execution of campaign runs: run keys, the SQLite results store, executors.

``plugdem.calibration`` decides *which* runs a campaign needs; this package executes
them (in this process, a local process pool or a Dask cluster), records each one before
and after it runs, and skips runs already finished, so a campaign can be stopped and
resumed at any point.
"""

from plugdem.runner.executors import (
    DaskExecutor,
    Executor,
    Interrupted,
    LocalExecutor,
    RunOutcome,
    RunSpec,
    SerialExecutor,
    default_layout,
    execute_run,
    interrupt_on_signals,
)
from plugdem.runner.keys import canonical_json, derive_seed, run_key, settings_hash
from plugdem.runner.lock import CampaignLock, CampaignLocked
from plugdem.runner.runner import ExperimentConfig, NeedsNewRuns, PlannedRun, Runner
from plugdem.runner.store import (
    STORE_NAME,
    RunRecord,
    Store,
    StoreDamaged,
    StoreError,
    StoreReadOnly,
)

__all__ = [
    "STORE_NAME", "CampaignLock", "CampaignLocked", "DaskExecutor", "Executor",
    "ExperimentConfig", "Interrupted", "LocalExecutor", "NeedsNewRuns", "PlannedRun",
    "RunOutcome", "RunRecord", "RunSpec", "Runner", "SerialExecutor", "Store", "StoreDamaged",
    "StoreError", "StoreReadOnly", "canonical_json", "default_layout", "derive_seed",
    "execute_run", "interrupt_on_signals", "run_key", "settings_hash",
]
