"""The survey's web page: index.html with the survey embedded, the vendored jsPsych, the survey's script and pictures.

`site_files(dataset_dir, config, mode)` gives every file of the site by its URL path;
`build_site` writes them into a folder that any static host serves (a crowdsourcing platform,
a university web space, even ``file://``: the survey definition is embedded in index.html, not
fetched). In ``static`` mode the page keeps the answers and, at the end, offers them as a JSON
file (and POSTs them to the config's ``submit_url`` where one is set); ``metriclearn-survey
import`` reads those files. In ``server`` mode (`metriclearn.survey.server`) the page posts each
question's answers as it is answered. In ``jatos`` mode (`metriclearn.survey.jatos`) the page
loads JATOS's jatos.js and hands JATOS the same answers file as the component's result data.

The definition holds what the page needs: the questions (their ids, tasks and pictures), m,
the criteria with their prompts, the config's texts and the SHA-256 of questions.csv, which
every answer file carries back so that it is never imported into another survey.

>>> import tempfile, shutil
>>> from metriclearn.data import load_dataset, write_dataset
>>> from metriclearn.survey.stimuli import render_stimuli
>>> data = load_dataset("datasets/planar3_sim")
>>> folder = tempfile.mkdtemp()
>>> _ = write_dataset(folder, data.questions.head(2), data.responses.head(0), data.metadata)
>>> _ = render_stimuli(folder)
>>> files = site_files(folder, load_config(None, data.criteria), "static")
>>> sorted(name for name in files if not name.startswith("stimuli/"))[:3]
['index.html', 'static/jspsych/LICENSE.md', 'static/jspsych/VERSIONS.json']
>>> shutil.rmtree(folder)
"""

from __future__ import annotations

import html
import json
from importlib import resources
from pathlib import Path
from typing import Any

from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.survey.config import load_config
from metriclearn.survey.stimuli import STIMULI, read_manifest

__all__ = ["DEFINITION_FORMAT", "MODES", "build_site", "load_config", "site_files", "survey_definition"]

DEFINITION_FORMAT = "metriclearn-survey"
MODES = ("static", "server", "jatos")
#: JATOS serves its own jatos.js beside every component's page; the survey's script needs it loaded first.
JATOS_SCRIPT = "jatos.js"
#: The page's scripts in load order: jsPsych, its two plugins, then the survey.
SCRIPTS = (
    "static/jspsych/jspsych.js",
    "static/jspsych/plugin-html-button-response.js",
    "static/jspsych/plugin-instructions.js",
    "static/metriclearn/survey.js",
)
STYLES = ("static/jspsych/jspsych.css", "static/metriclearn/survey.css")
PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
{styles}
</head>
<body>
<script id="survey-definition" type="application/json">{definition}</script>
{scripts}
</body>
</html>
"""


def survey_definition(dataset_dir: str | Path, config: dict[str, Any], mode: str) -> dict[str, Any]:
    """What the page runs: the questions with their pictures, the prompts, the texts, the mode."""
    if mode not in MODES:
        raise MetricLearnError(f"survey mode {mode!r} is unknown; expected one of {list(MODES)}")
    data = load_dataset(dataset_dir)
    manifest = read_manifest(dataset_dir)
    questions = []
    for question_id, task in zip(data.questions["question_id"].tolist(), data.questions["task"].tolist()):
        pictures = manifest["questions"].get(str(question_id))
        if pictures is None or len(pictures["choices"]) != data.m:
            raise MetricLearnError(
                f"{Path(dataset_dir) / STIMULI}: no pictures of question {question_id} with {data.m} "
                f"choices; run `metriclearn-survey render {dataset_dir}`"
            )
        questions.append(
            {
                "question_id": question_id,
                "task": task,
                "start": f"{STIMULI}/{pictures['start']}",
                "choices": [f"{STIMULI}/{name}" for name in pictures["choices"]],
            }
        )
    texts = {key: value for key, value in config.items() if key != "prompts"}
    return {
        "format": DEFINITION_FORMAT,
        "version": 1,
        "mode": mode,
        "questions_sha256": manifest["questions_sha256"],
        "robot": data.robot,
        "m": data.m,
        "questions": questions,
        "criteria": [{"criterion": c, "prompt": config["prompts"][c]} for c in data.criteria],
        "config": texts,
    }


def _static_file(name: str) -> bytes:
    return resources.files("metriclearn.survey").joinpath("static", *name.split("/")[1:]).read_bytes()


def static_names() -> list[str]:
    """The URL paths of the package's static files (jsPsych, the survey's script and style)."""
    root = resources.files("metriclearn.survey").joinpath("static")
    return [
        f"static/{folder.name}/{item.name}"
        for folder in root.iterdir()
        if folder.is_dir()
        for item in folder.iterdir()
        if item.is_file()
    ]


def site_files(dataset_dir: str | Path, config: dict[str, Any], mode: str) -> dict[str, bytes]:
    """Every file of the site by URL path (index.html, static/..., stimuli/...)."""
    definition = survey_definition(dataset_dir, config, mode)
    # "</script", "<!--" and "<script" change how HTML parses a script element's text (a criterion or prompt holding
    # "<!--<script>" would swallow the page's scripts): JSON's \u escapes keep every <, > and & out of the markup.
    embedded = json.dumps(definition, ensure_ascii=False)
    for character, escape in (("&", "\\u0026"), ("<", "\\u003c"), (">", "\\u003e")):
        embedded = embedded.replace(character, escape)
    page = PAGE.format(
        title=html.escape(config["title"]),
        definition=embedded,
        styles="\n".join(f'<link rel="stylesheet" href="{name}">' for name in STYLES),
        scripts="\n".join(
            f'<script src="{name}"></script>' for name in ((JATOS_SCRIPT,) if mode == "jatos" else ()) + SCRIPTS
        ),
    )
    files = {"index.html": page.encode()}
    files.update({name: _static_file(name) for name in static_names()})
    folder = Path(dataset_dir)
    for question in definition["questions"]:
        for name in (question["start"], *question["choices"]):
            files[name] = (folder / name).read_bytes()
    return files


def build_site(
    dataset_dir: str | Path, out: str | Path, config_path: str | Path | None = None, overwrite: bool = False
) -> list[Path]:
    """Write the static survey of a dataset into `out` (a new or empty folder, or any with overwrite); returns the files."""
    out = Path(out)
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise MetricLearnError(f"{out}: already holds files; choose a new folder or pass --overwrite")
    config = load_config(config_path, load_dataset(dataset_dir).criteria)
    files = site_files(dataset_dir, config, "static")
    out.mkdir(parents=True, exist_ok=True)
    root = out.resolve()
    written = []
    for name, payload in files.items():
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        # A link inside an --overwrite folder could lead a write elsewhere: every file lands under `out` or nowhere.
        if not path.resolve().is_relative_to(root):
            raise MetricLearnError(f"{path}: leads outside {out} (a link?); the site is written only inside --out")
        path.write_bytes(payload)
        written.append(path)
    return written
