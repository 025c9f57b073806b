"""The paper's experiment as a simulation: object, robot, human, sensors -> recordings.

Physics from first principles (Newton–Euler in the world frame, exact
integration under a zero-order-hold command with a first-order lag); sensor
streams as INTERFACES.md names them; ground truth beside every recording.
"""

from phri_analysis.simulate.bodies import paper_plate, random_body
from phri_analysis.simulate.models import RobotModel, SubjectModel, default_subjects
from phri_analysis.simulate.trial import SimulatedTrial, simulate_identification
from phri_analysis.simulate.truth import SensorNoise, Truth, read_truth, write_truth

__all__ = [
    "RobotModel",
    "SensorNoise",
    "SimulatedTrial",
    "SubjectModel",
    "Truth",
    "default_subjects",
    "paper_plate",
    "random_body",
    "read_truth",
    "simulate_identification",
    "write_truth",
]
