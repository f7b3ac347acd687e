"""Collecting real preferences: the questions as pictures and a browser survey (jsPsych) whose answers train directly.

Inside: `render_stimuli` (each question's start and choices as deterministic PNGs in
DATASET_DIR/stimuli/, `metriclearn.survey.stimuli`), the survey's texts (`load_config`,
`metriclearn.survey.config`), the site (`build_site`, `site_files`: index.html, the vendored
jsPsych and the survey's script, `metriclearn.survey.site`), what the page sends back, checked
(`metriclearn.survey.answers`), each participant's plan dealt by the server
(`metriclearn.survey.plan`), the invited ids (`metriclearn.survey.participants`), the SQLite
answer store (`AnswerStore`, `metriclearn.survey.store`), the WSGI app
(`metriclearn.survey.app`) and its waitress server (`make_server`, `metriclearn.survey.server`) and the collected answers as a dataset folder (`write_collected`,
`metriclearn.survey.collected`).
The command line is `metriclearn-survey` (`metriclearn.survey.command_line`); docs/survey.md
walks through a study.

>>> from metriclearn.survey import PAPER_PROMPTS
>>> sorted(PAPER_PROMPTS)
['closeness', 'naturalness', 'predictability', 'similarity']
"""

from metriclearn.survey.answers import Answer, AttentionResult, SubmissionError, SurveyKey, read_answers_file
from metriclearn.survey.collected import write_collected
from metriclearn.survey.config import PAPER_PROMPTS, load_config
from metriclearn.survey.server import make_server
from metriclearn.survey.site import build_site, site_files
from metriclearn.survey.stimuli import read_manifest, render_stimuli
from metriclearn.survey.store import AnswerStore

__all__ = [
    "Answer",
    "AnswerStore",
    "AttentionResult",
    "PAPER_PROMPTS",
    "SubmissionError",
    "SurveyKey",
    "build_site",
    "load_config",
    "make_server",
    "read_answers_file",
    "read_manifest",
    "render_stimuli",
    "site_files",
    "write_collected",
]
