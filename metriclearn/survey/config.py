"""The survey's texts and settings: consent, instructions, the prompt per criterion, attention checks.

A survey config is a YAML mapping whose keys override `DEFAULTS`; texts may hold HTML (they are
shown as written, so they come from the researcher, never from participants). The prompts of
the paper's four criteria are the paper's own sentences (Section IV, "Criteria for Metrics");
a dataset with other criteria needs a prompt for each in ``prompts``.

>>> config = survey_config({"attention_checks": 1}, ["naturalness", "closeness"])
>>> config["attention_checks"], config["prompts"]["closeness"][:36]
(1, 'In which answer choice is the robot ')
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from metriclearn.errors import MetricLearnError

__all__ = ["DEFAULTS", "PAPER_PROMPTS", "load_config", "survey_config"]

#: The paper's prompts (its "In which answer choice does is the robot closest" without the stray "does").
PAPER_PROMPTS = {
    "naturalness": "In which answer choice does the robot look most <b>natural</b>?",
    "similarity": "In which answer choice does the robot look most <b>visually similar</b> to the start position?",
    "closeness": "In which answer choice is the robot <b>closest</b> to the start position?",
    "predictability": "In which answer choice does the robot move how you would <b>expect</b> given the start "
    "configuration and red dot?",
}

DEFAULTS: dict[str, Any] = {
    "title": "Robot arm configurations",
    "consent": "<p>This study asks you to compare pictures of a robot arm. It takes about 15 minutes. Your answers are "
    "stored with the participant id you were given and no other personal information. You may stop at any "
    "time by closing this window.</p><p>Do you agree to take part?</p>",
    "consent_button": "I agree",
    "decline_button": "I do not agree",
    "declined": "<p>You did not agree to take part; the survey ends here. You may close this window.</p>",
    "instructions": [
        "<p>Each question shows a robot arm in its <b>start</b> configuration and a <b>red dot</b>, the place its hand "
        "must reach.</p><p>Below it are answer choices A, B, C, ...: configurations of the arm that all put the hand on "
        "the red dot.</p>",
        "<p>For every question, answer each prompt below the pictures by clicking a letter. The prompts ask different "
        "things, so their answers may differ. When all prompts are answered, click <b>Next</b>.</p><p>A few questions "
        "check your attention: they have one obviously right answer.</p>",
    ],
    "prompts": {},
    "attention_checks": 2,
    "attention_prompt": "Attention check: which answer choice shows <b>exactly the same</b> arm as the start?",
    "participant_parameter": "participant",
    "participant_question": "Please enter your participant id:",
    "progress_label": "Progress",
    "completion": "<p>Thank you, you have finished the survey.</p>",
    "completion_url": None,
    "submit_url": None,
}
_TEXT_OR_NULL = ("completion_url", "submit_url")


def _expect(label: str, key: str, ok: bool, expected: str, value: Any) -> None:
    if not ok:
        raise MetricLearnError(f"{label}: key {key!r} is {value!r}; expected {expected}")


def survey_config(
    overrides: Mapping[str, Any] | None, criteria: Sequence[str], label: str = "survey config"
) -> dict[str, Any]:
    """DEFAULTS updated by `overrides`, checked key by key, with a prompt for every criterion."""
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(DEFAULTS))
    if unknown:
        raise MetricLearnError(f"{label}: unknown keys {unknown}; expected keys among {sorted(DEFAULTS)}")
    config = {**DEFAULTS, **overrides}
    for key, default in DEFAULTS.items():
        value = config[key]
        if key in _TEXT_OR_NULL:
            _expect(
                label, key, value is None or (isinstance(value, str) and value.strip() != ""), "a URL or null", value
            )
        elif isinstance(default, str):
            _expect(label, key, isinstance(value, str) and value.strip() != "", "non-empty text", value)
    _expect(
        label,
        "instructions",
        isinstance(config["instructions"], list)
        and len(config["instructions"]) > 0
        and all(isinstance(page, str) and page.strip() for page in config["instructions"]),
        "a non-empty list of pages (text)",
        config["instructions"],
    )
    checks = config["attention_checks"]
    _expect(
        label,
        "attention_checks",
        isinstance(checks, int) and not isinstance(checks, bool) and 0 <= checks <= 20,
        "an integer in 0..20",
        checks,
    )
    prompts = config["prompts"]
    _expect(label, "prompts", isinstance(prompts, Mapping), "a mapping criterion -> prompt text", prompts)
    extra = sorted(set(prompts) - set(criteria))
    if extra:
        raise MetricLearnError(
            f"{label}: prompts for {extra}, which are not criteria of the dataset; expected criteria among "
            f"{list(criteria)}"
        )
    merged = {}
    for criterion in criteria:
        text = prompts.get(criterion, PAPER_PROMPTS.get(criterion))
        if not isinstance(text, str) or not text.strip():
            raise MetricLearnError(
                f"{label}: no prompt for criterion {criterion!r}; expected prompts: {{{criterion}: "
                "'In which answer choice ...?'}} (the paper's four criteria have default prompts)"
            )
        merged[criterion] = text
    config["prompts"] = merged
    return config


def load_config(path: str | Path | None, criteria: Sequence[str]) -> dict[str, Any]:
    """The survey config of a YAML file (or the defaults for None), checked as `survey_config` does."""
    if path is None:
        return survey_config(None, criteria)
    path = Path(path)
    if not path.is_file():
        raise MetricLearnError(
            f"survey config {str(path)!r} does not exist; expected a YAML file with keys among {sorted(DEFAULTS)}"
        )
    try:
        overrides = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise MetricLearnError(f"{path}: not valid UTF-8 YAML ({str(exc)[:300]})") from None
    if overrides is not None and not isinstance(overrides, Mapping):
        raise MetricLearnError(
            f"{path}: expected a mapping of keys among {sorted(DEFAULTS)}, got {type(overrides).__name__}"
        )
    return survey_config(overrides, criteria, str(path))
