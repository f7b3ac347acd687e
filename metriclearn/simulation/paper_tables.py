"""The paper's Tables I (planar3) and II (jaco7): the KL of the Euclidean and of the learned metric.

KL(answer frequencies || softmax(-||q_s - q_j||^2_M)) summed over the 18 questions of a task,
the Euclidean metric being I/sqrt(d) and the learned one Frobenius-normalised (full for
planar3, diagonal for jaco7), as printed in the paper (human data, 23 and 20 participants).
The simulated datasets are calibrated against these numbers (`datasets/*/README.md`), and the
analysis report shows a sweep's tables next to them.

>>> PAPER_KL["planar3"]["closeness"]["contraction"]
(13.22421051, 2.141058327)
>>> PAPER_FAMILY["jaco7"]
'diagonal'
"""

from __future__ import annotations

__all__ = ["PAPER_KL", "PAPER_FAMILY", "PAPER_PARTICIPANTS"]

#: robot -> criterion -> task -> (Euclidean KL, learned KL)
PAPER_KL: dict[str, dict[str, dict[str, tuple[float, float]]]] = {
    "planar3": {  # Table I
        "naturalness": {"contraction": (8.531006144, 2.090473224), "expansion": (3.840278556, 1.900694689)},
        "similarity": {"contraction": (12.0261777, 2.520342637), "expansion": (2.666917419, 1.664360558)},
        "closeness": {"contraction": (13.22421051, 2.141058327), "expansion": (2.699116968, 1.968807375)},
        "predictability": {"contraction": (6.767907939, 1.594664342), "expansion": (2.320071361, 1.66843745)},
    },
    "jaco7": {  # Table II
        "naturalness": {"contraction": (5.0758441747, 3.5453962573), "expansion": (11.26325615, 2.2152094803)},
        "similarity": {"contraction": (4.7339982443, 2.6521939985), "expansion": (12.05742235, 2.7618380878)},
        "closeness": {"contraction": (5.6072539842, 2.790643385), "expansion": (11.556934461, 2.4291169369)},
        "predictability": {"contraction": (4.8851149143, 2.92711599519), "expansion": (11.498342560, 3.2229499891)},
    },
}
#: The metric family the paper learned per robot.
PAPER_FAMILY = {"planar3": "full", "jaco7": "diagonal"}
#: Participants per study.
PAPER_PARTICIPANTS = {"planar3": 23, "jaco7": 20}
