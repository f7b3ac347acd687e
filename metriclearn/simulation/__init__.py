"""Simulated participants: the paper's stated population metrics, participants drawn around them, calibration.

`metriclearn.simulation.ground_truth` turns the paper's statements (Section III, Tables I/II)
into population metrics per criterion and task (`populations`); `metriclearn.simulation.simulate`
draws participants and their answers (`simulate_responses`, `ParticipantVariation`);
`metriclearn.simulation.calibration` picks the rationality and Euclidean-minded share per cell
whose expected KLs match the paper's tables (`PAPER_KL`, `metriclearn.simulation.paper_tables`).

>>> from metriclearn.simulation import PAPER_KL
>>> sorted(PAPER_KL)
['jaco7', 'planar3']
"""

from metriclearn.simulation.ground_truth import PAPER_METRICS, populations
from metriclearn.simulation.paper_tables import PAPER_KL
from metriclearn.simulation.simulate import ParticipantVariation, Simulation, participant_metrics, simulate_responses

__all__ = [
    "PAPER_KL",
    "PAPER_METRICS",
    "ParticipantVariation",
    "Simulation",
    "participant_metrics",
    "populations",
    "simulate_responses",
]
