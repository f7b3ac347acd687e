"""A real headless Chromium completes the survey as a participant would: against the server `metriclearn-survey serve`
runs, in a thread of the test process (answers exported from SQLite), and as a static build opened from disk (the
answers file imported); both folders load and train with `metriclearn-train dataset.path=...` (its config composed
in-process).

Needs Debian's `chromium` and `chromium-driver` (.ci/run installs them); skipped only where they are missing.
"""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from metriclearn.cli.train import run as train
from metriclearn.data import PreferenceDataset, load_dataset
from metriclearn.survey.adaptive import AdaptiveOptions

from checks import compose_config
from survey_helpers import POOL_ROWS, ThreadServer, small_dataset, survey_command

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="needs Debian's chromium and chromium-driver (apt-get install chromium chromium-driver)",
)
CRITERIA = ("naturalness", "similarity", "closeness", "predictability")


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1300,1000",
    ):
        options.add_argument(argument)
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """The small rendered dataset, rendered once: the tests read it and write only under their own tmp_path."""
    return small_dataset(tmp_path_factory.mktemp("survey") / "small")


def complete_survey(driver, url: str, expected_pages: int = 6) -> dict:
    """Agree, read the instructions, answer every prompt of every page (the attention checks by the start picture, the
    questions by the letter of the page's number), as a participant clicks; returns what the page recorded. The
    default 6 pages: 4 questions and the 2 default attention checks."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    wait = WebDriverWait(driver, 20)

    def click_button(text: str) -> None:
        button = wait.until(
            lambda d: next(
                (
                    b
                    for b in d.find_elements(By.TAG_NAME, "button")
                    if b.text.strip() == text and b.is_displayed() and b.is_enabled()
                ),
                False,
            )
        )
        button.click()

    driver.get(url)
    click_button("I agree")
    click_button("Next >")
    click_button("Next >")
    pages = 0
    while not driver.find_elements(By.CSS_SELECTOR, "body[data-survey-done='true']"):
        page = wait.until(
            lambda d: (
                d.find_elements(By.CSS_SELECTOR, ".ml-page")
                or d.find_elements(By.CSS_SELECTOR, "body[data-survey-done='true']")
            )
        )[0]
        if page.get_attribute("data-kind") is None:
            break
        label = page.find_element(By.CSS_SELECTOR, ".ml-label").text
        assert label == f"Question {pages + 1} of {expected_pages}", label
        assert driver.find_element(By.ID, "jspsych-progressbar-inner").value_of_css_property("width") != "0px"
        if page.get_attribute("data-kind") == "check":
            start = page.find_element(By.CSS_SELECTOR, ".ml-start img").get_attribute("src")
            pictures = [img.get_attribute("src") for img in page.find_elements(By.CSS_SELECTOR, ".ml-choice img")]
            page.find_elements(By.CSS_SELECTOR, ".ml-option")[pictures.index(start)].click()
        else:
            for prompt in page.find_elements(By.CSS_SELECTOR, ".ml-prompt"):
                prompt.find_elements(By.CSS_SELECTOR, ".ml-option")[pages % 4].click()
        page.find_element(By.CSS_SELECTOR, ".ml-next").click()
        wait.until(lambda d, shown=page: shown not in d.find_elements(By.CSS_SELECTOR, ".ml-page"))
        pages += 1
    assert pages == expected_pages
    return driver.execute_script("return window.metriclearnAnswers")


def check_collected(folder, recorded: dict, participant: str) -> None:
    """The folder is a valid dataset of the participant's answers, each the choice shown at the clicked position."""
    data = load_dataset(folder)
    assert data.metadata["simulated"] is False and "ground_truth" not in data.metadata
    expected = sorted(
        (participant, a["question_id"], a["criterion"], a["choice_order"][a["position"]]) for a in recorded["answers"]
    )
    assert sorted(data.responses.itertuples(index=False, name=None)) == expected and len(expected) == 16
    assert PreferenceDataset(data, "naturalness", "contraction").batch()["counts"].sum().item() == 2
    with open(folder / "attention.csv", newline="") as file:
        checks = list(csv.DictReader(file))
    assert len(checks) == 2 and all(c["clicked"] == "start" and c["passed"] == "True" for c in checks), checks


def test_a_participant_completes_the_served_and_the_static_survey_and_both_train(browser, dataset, tmp_path):
    db = tmp_path / "answers.sqlite"
    server = ThreadServer(dataset, db)  # the page's requests are the test, not the server's process
    try:
        served = complete_survey(browser, f"{server.url}/?participant=alice")
    finally:
        server.stop()
    served_out = tmp_path / "served"
    code, _, stderr = survey_command("export", "--db", db, "--out", served_out, "--exclude-inattentive")
    assert code == 0, stderr
    check_collected(served_out, served, "alice")
    assert "finished" in (served_out / "participants.csv").read_text().splitlines()[0]
    assert (served_out / "participants.csv").read_text().splitlines()[1].split(",")[2] != ""  # reached the end

    site = tmp_path / "site"
    code, _, stderr = survey_command("build", dataset, "--out", site)
    assert code == 0, stderr
    static = complete_survey(browser, f"{(site / 'index.html').as_uri()}?participant=bob")
    assert {a["question_position"] for a in static["answers"]} == {0, 1, 2, 3}
    answers_file = tmp_path / "answers-bob.json"
    answers_file.write_text(json.dumps(static))
    imported = tmp_path / "imported"
    code, _, stderr = survey_command("import", answers_file, "--dataset", dataset, "--out", imported)
    assert code == 0, stderr
    check_collected(imported, static, "bob")

    # both folders train as `metriclearn-train dataset.path=FOLDER task=contraction` does (the config composed in-process)
    fits = [
        train(compose_config("config", f"dataset.path={folder}", "logger=none", "task=contraction"), tmp_path / name)
        for name, folder in (("served_fit", served_out), ("imported_fit", imported))
    ]
    assert all(fit["n_questions"] == 2 for fit in fits), fits


def test_html_comment_and_script_openers_in_the_survey_texts_leave_the_page_working(browser, dataset, tmp_path):
    # "<!--<script>" inside a script element's text puts HTML's parser in a state where the next "</script>" no longer
    # ends it: the page's own scripts would be swallowed and the page stay blank.
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    config = tmp_path / "survey.yaml"
    config.write_text(
        "title: 'Arms <!--<script>'\nconsent_button: 'I agree <!--<script>'\n"
        "prompts: {closeness: 'Which is <!--<script> closest? </script><script>window.hacked=1</script>'}\n"
    )
    site = tmp_path / "site"
    code, _, stderr = survey_command("build", dataset, "--out", site, "--config", config)
    assert code == 0, stderr
    browser.get(f"{(site / 'index.html').as_uri()}?participant=carol")
    button = WebDriverWait(browser, 20).until(
        lambda d: next((b for b in d.find_elements(By.TAG_NAME, "button") if b.text.startswith("I agree")), False)
    )
    assert button.is_displayed()  # texts are HTML: the button shows "I agree", its comment hidden
    assert browser.execute_script("return window.hacked === undefined && typeof initJsPsych === 'function'")


#: JATOS's jatos.js as a component page meets it (JATOS itself, a Java server, is not installable here): the calls the
#: survey makes, with the result data kept on the window instead of sent to JATOS.
JATOS_STAND_IN = """window.jatos = {
  urlQueryParameters: Object.fromEntries(new URLSearchParams(window.location.search)),
  workerId: "41",
  onLoad(callback) { setTimeout(callback, 0); },
  submitResultData(data) { window.jatosResult = data; return Promise.resolve(); },
  endStudyWithoutRedirect(successful, message) { window.jatosEnded = [successful, message]; return Promise.resolve(); },
};
"""


def test_the_jatos_study_submits_the_answers_file_that_import_reads(browser, dataset, tmp_path):
    import zipfile

    archive = tmp_path / "study.jzip"
    code, _, stderr = survey_command("build", dataset, "--jatos", "--out", archive)
    assert code == 0, stderr
    with zipfile.ZipFile(archive) as jzip:
        jzip.extractall(tmp_path / "jatos")
    [assets] = [path for path in (tmp_path / "jatos").iterdir() if path.is_dir()]
    (assets / "jatos.js").write_text(JATOS_STAND_IN)
    recorded = complete_survey(browser, f"{(assets / 'index.html').as_uri()}?participant=erin")
    submitted = browser.execute_script("return window.jatosResult")
    assert browser.execute_script("return window.jatosEnded") == [True, "finished"]
    assert "\n" not in submitted and json.loads(submitted) == recorded

    results = tmp_path / "jatos_results.zip"
    with zipfile.ZipFile(results, "w") as out:
        out.writestr("study_result_1/comp-result_1/data.txt", submitted)
    imported = tmp_path / "imported"
    code, _, stderr = survey_command("import", results, "--dataset", dataset, "--out", imported)
    assert code == 0, stderr
    check_collected(imported, recorded, "erin")


def test_a_participant_completes_an_adaptive_survey_and_the_export_trains(browser, tmp_path):
    pool = small_dataset(tmp_path / "pool", POOL_ROWS)
    db = tmp_path / "answers.sqlite"
    server = ThreadServer(pool, db, adaptive=AdaptiveOptions("information_gain", questions=3))
    try:
        recorded = complete_survey(browser, f"{server.url}/?participant=carol", expected_pages=5)
    finally:
        server.stop()
    out = tmp_path / "collected"
    code, _, stderr = survey_command("export", "--db", db, "--out", out)
    assert code == 0, stderr
    data = load_dataset(out)
    asked = sorted({a["question_id"] for a in recorded["answers"]})
    assert len(asked) == 3 and sorted(set(data.responses["question_id"])) == asked and len(data.responses) == 12
    with open(out / "answer_times.csv", newline="") as file:
        times = list(csv.DictReader(file))
    assert {row["policy"] for row in times} == {"information_gain"}
    versions = {int(row["question_position"]): int(row["estimate_version"]) for row in times}
    assert versions[0] == 0 and versions[0] <= versions[1] <= versions[2], versions  # the prior, then refits
    assert {int(row["pool_index"]) for row in times} == {POOL_ROWS.index(q) for q in asked}
    # the unequal counts (most pool questions unanswered) train as any dataset does
    task = data.questions.set_index("question_id").loc[asked[0], "task"]
    fit = train(compose_config("config", f"dataset.path={out}", "logger=none", f"task={task}"), tmp_path / "fit")
    assert fit["n_questions"] == sum(data.questions.set_index("question_id").loc[asked, "task"] == task)
