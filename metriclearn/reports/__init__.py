"""What a sweep's jobs and a study add up to: KL tables, intervals, the self-contained HTML report, output folders.

`load_jobs` and `kl_tables` (`metriclearn.reports.sweep_summary`) read each job's metrics.json
(never a log); `summarize_sweep` (`metriclearn.reports.sweep_tables`) writes the tables as CSV and
markdown; `sweep_bars` (`metriclearn.reports.kl_intervals`) gives the KL bars with 95%
intervals; `HtmlReport` (`metriclearn.reports.html_report`) assembles tables and figures into
one HTML file, and `build_report` (`metriclearn.reports.sweep_report`) makes a sweep's.
`write_power_study` (`metriclearn.reports.power_report`) and `write_start_dependence`
(`metriclearn.reports.start_dependence_report`) write a study's folder with its figures.

>>> from metriclearn.reports import PAPER_CRITERIA
>>> PAPER_CRITERIA[0]
'naturalness'
"""

from metriclearn.reports.html_report import HtmlReport
from metriclearn.reports.kl_intervals import sweep_bars
from metriclearn.reports.sweep_summary import PAPER_CRITERIA, PAPER_TASKS, Job, kl_tables, load_jobs, records_frame

__all__ = [
    "PAPER_CRITERIA",
    "PAPER_TASKS",
    "HtmlReport",
    "Job",
    "kl_tables",
    "load_jobs",
    "records_frame",
    "sweep_bars",
]
