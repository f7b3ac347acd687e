"""The survey's parts without a browser: deterministic pictures, stale pictures refused, the config's checks, answers
files imported (exclusions, answers of another survey, a participant twice), the site's embedded definition."""

from __future__ import annotations

import csv
import json
import re

import pytest

from metriclearn.data import load_dataset, write_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.survey import load_config, render_stimuli, site_files
from metriclearn.survey.answers import ANSWERS_FORMAT
from metriclearn.survey.jspsych_files import JSPSYCH_FOLDER, VERSIONS, check
from metriclearn.survey.stimuli import file_sha256

from survey_helpers import REPO, small_dataset, survey_command

CRITERIA = ("naturalness", "similarity", "closeness", "predictability")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return small_dataset(tmp_path_factory.mktemp("survey") / "small")


def test_pictures_are_deterministic_and_stale_ones_are_refused(dataset, tmp_path):
    before = {path.name: path.read_bytes() for path in (dataset / "stimuli").iterdir()}
    copy = tmp_path / "copy"
    data = load_dataset(dataset)
    write_dataset(copy, data.questions, data.responses, data.metadata)
    manifest = render_stimuli(copy)
    assert {path.name: path.read_bytes() for path in (copy / "stimuli").iterdir()} == before
    assert len(manifest["sha256"]) == 4 * 5 and manifest["questions"]["18"]["choices"][3] == "q18_choice3.png"
    assert len({before[f"q0_choice{j}.png"] for j in range(4)}) == 4  # the choices differ, so do their pictures

    (copy / "stimuli" / "q1_choice2.png").write_bytes(before["q1_choice0.png"])
    with pytest.raises(
        MetricLearnError, match=r"q1_choice2.png: missing, a link, or changed .* `metriclearn-survey render"
    ):
        site_files(copy, load_config(None, CRITERIA), "static")
    write_dataset(copy, data.questions.iloc[:3], data.responses, data.metadata, overwrite=True)
    with pytest.raises(MetricLearnError, match="drawn from another questions.csv"):
        site_files(copy, load_config(None, CRITERIA), "static")


def test_the_config_is_checked_key_by_key(tmp_path):
    config = tmp_path / "survey.yaml"
    config.write_text("attention_checks: 1\nconsent: <p>Agree?</p>\nprompts: {closeness: 'Which is nearest?'}\n")
    loaded = load_config(config, CRITERIA)
    assert loaded["consent"] == "<p>Agree?</p>" and loaded["prompts"]["closeness"] == "Which is nearest?"
    assert loaded["prompts"]["naturalness"].startswith("In which answer choice does the robot look most <b>natural")
    for text, message in [
        ("colour: red\n", r"unknown keys \['colour'\]"),
        ("attention_checks: -1\n", "'attention_checks' is -1; expected an integer in 0..20"),
        ("instructions: []\n", "'instructions' is \\[\\]; expected a non-empty list"),
        ("prompts: {beauty: 'Which?'}\n", r"prompts for \['beauty'\], which are not criteria"),
    ]:
        config.write_text(text)
        with pytest.raises(MetricLearnError, match=message):
            load_config(config, CRITERIA)
    with pytest.raises(MetricLearnError, match="no prompt for criterion 'comfort'"):
        load_config(None, ["comfort"])


def test_the_page_embeds_the_survey_and_nothing_ends_its_script_early(dataset, tmp_path):
    config = tmp_path / "survey.yaml"
    config.write_text("completion: '<p>Done</p><script>alert(1)</script>'\n")
    page = site_files(dataset, load_config(config, CRITERIA), "server")["index.html"].decode()
    embedded = page.split('type="application/json">', 1)[1].split("</script>", 1)[0]
    definition = json.loads(embedded)
    assert definition["mode"] == "server" and definition["m"] == 4
    assert [q["question_id"] for q in definition["questions"]] == [0, 1, 18, 19]
    assert definition["config"]["completion"] == "<p>Done</p><script>alert(1)</script>"


def answers_file(path, participant: str, sha: str, choice_position: int, check_position: int) -> None:
    answers = [
        {
            "question_id": q,
            "criterion": c,
            "position": choice_position,
            "choice_order": [3, 2, 1, 0],
            "question_position": k,
            "rt_ms": 900.0 + k,
        }
        for k, q in enumerate((0, 1, 18, 19))
        for c in CRITERIA
    ]
    attention = [
        {"check_index": 0, "question_id": 1, "position": check_position, "choice_order": [2, -1, 0, 3], "rt_ms": 700.0}
    ]
    path.write_text(
        json.dumps(
            {
                "format": ANSWERS_FORMAT,
                "version": 1,
                "questions_sha256": sha,
                "participant_id": participant,
                "started": "2026-01-01T10:00:00Z",
                "finished": "2026-01-01T10:15:00Z",
                "user_agent": "test",
                "answers": answers,
                "attention": attention,
            }
        )
    )


def test_answers_files_import_into_a_dataset_with_exclusions(dataset, tmp_path):
    sha = file_sha256(dataset / "questions.csv")
    answers_file(tmp_path / "a.json", "ann", sha, choice_position=0, check_position=1)  # passes: -1 is at position 1
    answers_file(tmp_path / "b.json", "ben", sha, choice_position=1, check_position=0)  # fails
    code, stdout, stderr = survey_command(
        "import", tmp_path / "a.json", tmp_path / "b.json", "--dataset", dataset, "--out", tmp_path / "all"
    )
    assert code == 0, stderr
    assert stdout.strip() == f"imported 32 answers of 2 participants into {tmp_path / 'all'}"
    data = load_dataset(tmp_path / "all")
    assert data.responses.groupby("participant_id")["choice"].unique().map(list).to_dict() == {"ann": [3], "ben": [2]}
    assert data.metadata["survey"]["failed_attention"] == ["ben"] and data.metadata["survey"]["excluded"] == []
    assert (tmp_path / "all" / "questions.csv").read_bytes() == (dataset / "questions.csv").read_bytes()

    code, _, stderr = survey_command(
        "import",
        tmp_path / "a.json",
        tmp_path / "b.json",
        "--dataset",
        dataset,
        "--out",
        tmp_path / "attentive",
        "--exclude-inattentive",
    )
    assert code == 0, stderr
    assert set(load_dataset(tmp_path / "attentive").responses["participant_id"]) == {"ann"}
    with open(tmp_path / "attentive" / "participants.csv", newline="") as file:
        rows = {row["participant_id"]: row for row in csv.DictReader(file)}
    assert (rows["ben"]["excluded"], rows["ben"]["attention_passed"], rows["ann"]["excluded"]) == ("True", "0", "False")
    with open(tmp_path / "attentive" / "answer_times.csv", newline="") as file:
        times = list(csv.DictReader(file))
    assert len(times) == 32 and times[0]["choice_order"] == "3 2 1 0"


def test_import_refuses_answers_of_another_survey_and_a_participant_twice(dataset, tmp_path):
    sha = file_sha256(dataset / "questions.csv")
    answers_file(tmp_path / "a.json", "ann", sha, 0, 1)
    answers_file(tmp_path / "again.json", "ann", sha, 2, 1)
    answers_file(tmp_path / "other.json", "cat", "0" * 64, 0, 1)
    (tmp_path / "broken.json").write_text("{")
    for files, message in [
        (["a.json", "again.json"], "participant 'ann' is also the participant of"),
        (["other.json"], "answers to another questions.csv"),
        (["broken.json"], "broken.json: not valid JSON"),
        (["missing.json"], "answers file .*missing.json' does not exist"),
    ]:
        code, _, stderr = survey_command(
            "import", *(tmp_path / f for f in files), "--dataset", dataset, "--out", tmp_path / "out"
        )
        assert code == 2 and len(stderr.splitlines()) == 1, stderr
        assert re.search(message, stderr), stderr
    assert not (tmp_path / "out").exists()


def test_the_vendored_jspsych_files_are_the_recorded_versions():
    assert check(JSPSYCH_FOLDER) == []
    record = json.loads((JSPSYCH_FOLDER / VERSIONS).read_text())
    assert {entry["version"] for entry in record.values()} == {"8.3.0", "2.1.0"}


def test_build_draws_the_pictures_of_a_dataset_that_has_none(tmp_path):
    data = load_dataset(REPO / "datasets" / "planar3_sim")
    write_dataset(tmp_path / "bare", data.questions.iloc[[0, 18]], data.responses.head(0), data.metadata)
    code, stdout, stderr = survey_command("build", tmp_path / "bare", "--out", tmp_path / "site")
    assert code == 0, stderr
    assert "rendering question pictures" in stderr and "2/2" in stderr  # the progress bar
    assert (tmp_path / "site" / "stimuli" / "q18_choice3.png").read_bytes() == (
        tmp_path / "bare" / "stimuli" / "q18_choice3.png"
    ).read_bytes()
    code, _, stderr = survey_command("build", tmp_path / "missing", "--out", tmp_path / "site2")
    assert code == 2 and "does not exist" in stderr and not (tmp_path / "missing").exists()
