"""`metriclearn-survey build --jatos` and JATOS's exports imported: the archive holds what JATOS 3.8-3.10 imports (by
the rules of JATOS's own source: two top-level entries, the .jas record, valid names), and `import` reads JATOS's
results archive and plain-text export and refuses what is not one."""

from __future__ import annotations

import hashlib
import json
import re
import uuid
import zipfile

import pytest

from survey_helpers import small_dataset, survey_command

CRITERIA = ("naturalness", "similarity", "closeness", "predictability")
#: JATOS's IOUtils.REGEX_ILLEGAL_IN_FILENAME (dirName) and ComponentProperties' htmlFilePath pattern, as in its source.
ILLEGAL_IN_DIR_NAME = re.compile(r"[\s\n\r\t\f*?\"\\\0/,`<>|:~!§$%&^°]")
INVALID_DIR_NAMES = {"jatos", "publix", "public", "assets", "study_assets_root", "study_assets"}
HTML_FILE_PATH = re.compile(r"^[\w\d_-][\w\d/_-]*\.[\w\d_-]+$", re.ASCII)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return small_dataset(tmp_path_factory.mktemp("survey") / "small")


def test_the_archive_is_a_study_jatos_imports_and_its_bytes_repeat(dataset, tmp_path):
    code, stdout, stderr = survey_command("build", dataset, "--jatos", "--out", tmp_path / "study.jzip")
    assert code == 0 and "import it in JATOS" in stdout, stderr
    with zipfile.ZipFile(tmp_path / "study.jzip") as archive:
        names = archive.namelist()
        top = {name.split("/")[0] for name in names}
        jas = [name for name in names if name.endswith(".jas")]
        assert len(top) == 2 and len(jas) == 1 and "/" not in jas[0]  # one .jas and one assets folder, nothing else
        assert not any(name.endswith("/") for name in names) and len(set(names)) == len(names)
        record = json.loads(archive.read(jas[0]).decode("utf-8"))
        folder = (top - {jas[0]}).pop()
        page = archive.read(f"{folder}/index.html").decode()
        assert {f"{folder}/stimuli/q18_choice3.png", f"{folder}/static/metriclearn/survey.js"} <= set(names)
    assert list(record) == ["version", "data"] and record["version"] == "3"
    study = record["data"]
    sha = hashlib.sha256((dataset / "questions.csv").read_bytes()).hexdigest()
    assert study["dirName"] == folder == f"metriclearn_{sha[:12]}" and jas[0] == f"{folder}.jas"
    assert not ILLEGAL_IN_DIR_NAME.search(folder) and folder not in INVALID_DIR_NAMES and len(folder) <= 255
    assert study["title"] == "Robot arm configurations" and study["jsonData"] is None and study["batchList"] == []
    [component] = study["componentList"]
    assert HTML_FILE_PATH.fullmatch(component["htmlFilePath"]) and component["htmlFilePath"] == "index.html"
    assert all(uuid.UUID(value).version == 5 for value in (study["uuid"], component["uuid"]))
    assert page.index('<script src="jatos.js">') < page.index('<script src="static/jspsych/jspsych.js">')
    assert '"mode": "jatos"' in page

    again = tmp_path / "again.jzip"
    assert survey_command("build", dataset, "--jatos", "--out", again)[0] == 0
    assert again.read_bytes() == (tmp_path / "study.jzip").read_bytes()
    for args, message in [
        (["--out", str(tmp_path / "study.jzip")], "already exists"),
        (["--out", str(tmp_path / "study.zip")], "a JATOS study archive is a .jzip file"),
    ]:
        code, _, stderr = survey_command("build", dataset, "--jatos", *args)
        assert code == 2 and message in stderr and len(stderr.splitlines()) == 1, stderr
    config = tmp_path / "survey.yaml"
    config.write_text("title: 'Arms <b>now</b>'\n")
    code, _, stderr = survey_command("build", dataset, "--jatos", "--out", tmp_path / "html.jzip", "--config", config)
    assert code == 2 and "cannot be a JATOS study's title" in stderr


def answers(participant: str, sha: str, position: int) -> dict:
    return {
        "format": "metriclearn-survey-answers",
        "version": 1,
        "questions_sha256": sha,
        "participant_id": participant,
        "started": "2026-12-21T10:00:00Z",
        "finished": "2026-12-21T10:10:00Z",
        "user_agent": "test",
        "answers": [
            {
                "question_id": 0,
                "criterion": c,
                "position": position,
                "choice_order": [3, 2, 1, 0],
                "question_position": 0,
                "rt_ms": 800.0,
            }
            for c in CRITERIA
        ],
        "attention": [],
    }


def test_jatos_results_archives_and_text_exports_import_and_bad_ones_are_refused(dataset, tmp_path):
    sha = hashlib.sha256((dataset / "questions.csv").read_bytes()).hexdigest()
    archive = tmp_path / "jatos_results_20261221.zip"
    with zipfile.ZipFile(archive, "w") as out:  # as JATOS writes it, 3.8.1's leading "/" on one entry
        out.writestr("metadata.json", "{}")
        out.writestr("study_result_12/comp-result_34/data.txt", json.dumps(answers("ann", sha, 0)))
        out.writestr("/study_result_13/comp-result_35/data.txt", json.dumps(answers("bob", sha, 1)))
        out.writestr("study_result_13/comp-result_35/files/upload.bin", b"\0")
    code, stdout, stderr = survey_command("import", archive, "--dataset", dataset, "--out", tmp_path / "from_zip")
    assert code == 0 and "8 answers of 2 participants" in stdout, stderr
    text = tmp_path / "jatos_results_data_20261221.txt"
    text.write_text(json.dumps(answers("cat", sha, 2)) + "\n" + json.dumps(answers("dan", sha, 3)) + "\n")
    code, stdout, stderr = survey_command("import", text, "--dataset", dataset, "--out", tmp_path / "from_text")
    assert code == 0 and "8 answers of 2 participants" in stdout, stderr
    responses = (tmp_path / "from_text" / "responses.csv").read_text().splitlines()
    assert "cat,0,closeness,1" in responses and "dan,0,closeness,0" in responses  # choice_order[position]

    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w") as out:
        out.writestr("metadata.json", "{}")
    broken = tmp_path / "broken.txt"
    broken.write_text(json.dumps(answers("eve", sha, 0)) + "\n{not json\n")
    twice = tmp_path / "twice.txt"
    twice.write_text(json.dumps(answers("fay", sha, 0)) + "\n" + json.dumps(answers("fay", sha, 1)) + "\n")
    for path, message in [
        (empty, "no study_result_<id>/comp-result_<id>/data.txt in it"),
        (broken, "broken.txt, line 2: not valid JSON"),
        (twice, "twice.txt, line 2: participant 'fay' is also the participant of"),
        (tmp_path / "fake.zip", "does not exist"),
    ]:
        code, _, stderr = survey_command("import", path, "--dataset", dataset, "--out", tmp_path / "never")
        assert code == 2 and message in stderr and len(stderr.splitlines()) == 1, stderr
    (tmp_path / "notzip.zip").write_text("plain")
    code, _, stderr = survey_command(
        "import", tmp_path / "notzip.zip", "--dataset", dataset, "--out", tmp_path / "never"
    )
    assert code == 2 and "not a zip file" in stderr
    assert not (tmp_path / "never").exists()
