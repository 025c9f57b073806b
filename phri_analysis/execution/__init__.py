"""One execution layer: in-process, local processes, Dask distributed, SLURM / PBS.

``run_tasks`` runs a pure per-trial function over many items and returns one
``TaskOutcome`` per item; ``ResultCache`` skips unchanged work; ``ClusterSpec``
describes dask-jobqueue workers.  Dask is optional and imported only when a
scheduler or a cluster is asked for.
"""

from phri_analysis.execution.cache import ResultCache, input_digest, task_name
from phri_analysis.execution.cluster import CLUSTER_KINDS, ClusterSpec, require_dask
from phri_analysis.execution.runner import TaskOutcome, run_tasks
from phri_analysis.execution.tasks import (
    ESTIMATION_METHODS,
    EstimateTask,
    estimate_recording,
    jsonable,
)

__all__ = [
    "CLUSTER_KINDS",
    "ESTIMATION_METHODS",
    "ClusterSpec",
    "EstimateTask",
    "ResultCache",
    "TaskOutcome",
    "estimate_recording",
    "input_digest",
    "jsonable",
    "require_dask",
    "run_tasks",
    "task_name",
]
