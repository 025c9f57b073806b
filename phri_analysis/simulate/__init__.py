"""The paper's experiment as a simulation: object, robot, human, sensors -> recordings.

Physics from first principles (Newton–Euler in the world frame, exact
integration of a lagging robot under ramped setpoints); sensor streams as
docs/RECORDING_FORMAT.md names them; ground truth beside every recording.

* :func:`simulate_identification` — the identification run (V-B)
* :func:`simulate_study_trial` — one trial of the user study (V-C)
* :func:`simulate_study` — a whole study written to disk with ``study.csv``
"""

from phri_analysis.simulate.bodies import paper_plate, random_body, random_carried_object
from phri_analysis.simulate.models import RobotModel, SubjectModel, default_subjects
from phri_analysis.simulate.study import (
    CONDITIONS,
    simulate_study,
    simulate_study_trial,
    study_plan,
)
from phri_analysis.simulate.trial import SimulatedTrial, simulate_identification
from phri_analysis.simulate.truth import SensorNoise, Truth, read_truth, write_truth

__all__ = [
    "CONDITIONS",
    "RobotModel",
    "SensorNoise",
    "SimulatedTrial",
    "SubjectModel",
    "Truth",
    "default_subjects",
    "paper_plate",
    "random_body",
    "random_carried_object",
    "read_truth",
    "simulate_identification",
    "simulate_study",
    "simulate_study_trial",
    "study_plan",
    "write_truth",
]
