"""Active question design: choose the questions that teach the most about M from a pool of the generator's.

Inside: `draw_pool` (candidates of the paper's generator, with its filters; `check_pool` runs the
filters again on any pool), the criteria `CRITERIA` (``random``, ``d_optimal``,
``information_gain``), `select` (the chosen questions in the questions.csv schema) and `choose`
(their pool rows), the priors (`metriclearn.design.posterior`, `metriclearn.design.laplace`) and
`DesignOptions`. docs/design.md says what each criterion optimises and its limits.

>>> sorted(CRITERIA)
['d_optimal', 'information_gain', 'random']
"""

from metriclearn.design.design_problem import DesignOptions
from metriclearn.design.pool import Pool, check_pool, draw_pool
from metriclearn.design.selection import CRITERIA, choose, prior_record, select

__all__ = ["CRITERIA", "DesignOptions", "Pool", "check_pool", "choose", "draw_pool", "prior_record", "select"]
