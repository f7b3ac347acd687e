"""Who may take a served survey: the researcher's list of invited participant ids.

``serve --invited ids.txt`` binds the survey to those ids: one per line (blank lines and lines
starting with ``#`` are skipped), each valid as `check_participant_id` requires and listed once.
A session for any other id is refused (403), so that nobody can take an invited participant's id
first. A participant whose browser lost its token gets a new one from the researcher
(``metriclearn-survey reissue``, `metriclearn.survey.store.AnswerStore.reissue`).

>>> import tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "ids.txt")
>>> _ = open(path, "w").write("# invited\\np01\\n\\np02\\n")
>>> sorted(load_invited(path))
['p01', 'p02']
"""

from __future__ import annotations

from pathlib import Path

from metriclearn.errors import MetricLearnError
from metriclearn.survey.answers import SubmissionError, check_participant_id

__all__ = ["load_invited"]


def load_invited(path: str | Path) -> frozenset[str]:
    """The invited participant ids of a text file, one per line; a bad, repeated or missing id names its line."""
    path = Path(path)
    if not path.is_file():
        raise MetricLearnError(
            f"invited ids {str(path)!r} is not a file; expected a text file with one participant id per line"
        )
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise MetricLearnError(f"{path}: not UTF-8 text ({exc}); expected one participant id per line") from None
    seen: dict[str, int] = {}
    for number, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        try:
            check_participant_id(f"{path}:{number}", text)
        except SubmissionError as exc:
            raise MetricLearnError(str(exc)) from None
        if text in seen:
            raise MetricLearnError(
                f"{path}:{number}: participant id {text!r} is listed again (first on line {seen[text]}); each id once"
            )
        seen[text] = number
    if not seen:
        raise MetricLearnError(f"{path}: lists no participant id; expected one id per line")
    return frozenset(seen)
