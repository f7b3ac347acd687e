"""PreferenceDataset and PreferenceDataModule: shapes, counts, selections and seeded splits."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np
import pandas as pd
import pytest
import torch

from metriclearn.data import PreferenceDataset, load_dataset, split_questions, write_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.learning.lightning import PreferenceDataModule

from simulated_datasets import small_dataset


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "ds"
    write_dataset(path, *small_dataset())
    return path


@pytest.fixture(scope="module")
def data(folder):
    return load_dataset(folder)


def crosstab_counts(responses: pd.DataFrame, criterion: str, question_ids: list[int], m: int) -> torch.Tensor:
    """Answer counts by pandas, independently of the dataset's index_put."""
    table = pd.crosstab(
        responses.loc[responses.criterion == criterion, "question_id"],
        responses.loc[responses.criterion == criterion, "choice"],
    )
    table = table.reindex(index=question_ids, columns=range(m), fill_value=0)
    return torch.tensor(table.to_numpy(), dtype=torch.float64)


def test_items_and_batch_shapes(data):
    ds = PreferenceDataset(data, "naturalness")
    assert len(ds) == 4
    item = ds[1]
    assert item["start"].shape == (3,) and item["choices"].shape == (4, 3)
    assert item["probs"].shape == (4,) and item["counts"].shape == (4,)
    assert item["question_id"].dtype == torch.int64 and item["question_id"].ndim == 0
    assert all(v.dtype == torch.float64 for k, v in item.items() if k != "question_id")
    batch = ds.batch()
    assert batch["start"].shape == (4, 3) and batch["choices"].shape == (4, 4, 3)
    assert batch["probs"].shape == (4, 4) and batch["counts"].shape == (4, 4) and batch["question_id"].shape == (4,)


def test_counts_and_probabilities_match_the_responses(data):
    ds = PreferenceDataset(data, "closeness")
    counts = crosstab_counts(data.responses, "closeness", ds.question_ids, 4)
    torch.testing.assert_close(ds.batch()["counts"], counts, atol=0, rtol=0)
    torch.testing.assert_close(ds.batch()["probs"], counts / 3.0, atol=1e-15, rtol=0)  # 3 participants


def test_start_and_choices_come_from_the_question_rows(data):
    ds = PreferenceDataset(data, "naturalness", questions=[3, 0])
    row = data.questions.set_index("question_id").loc[3]
    assert ds.question_ids == [3, 0]
    torch.testing.assert_close(
        ds[0]["start"], torch.tensor([row.start_shoulder, row.start_elbow, row.start_wrist], dtype=torch.float64)
    )
    torch.testing.assert_close(
        ds[0]["choices"][2],
        torch.tensor([row.choice2_shoulder, row.choice2_elbow, row.choice2_wrist], dtype=torch.float64),
    )


def test_task_selects_its_questions(data):
    assert PreferenceDataset(data, "naturalness", "contraction").question_ids == [0, 1]
    assert PreferenceDataset(data, "naturalness", "expansion").question_ids == [2, 3]


def test_repeated_participants_count_again(data):
    ds = PreferenceDataset(data, "naturalness", participants=["p01", "p01", "p03"])
    picked = data.responses[data.responses.criterion == "naturalness"]
    once = crosstab_counts(picked[picked.participant_id == "p01"], "naturalness", ds.question_ids, 4)
    third = crosstab_counts(picked[picked.participant_id == "p03"], "naturalness", ds.question_ids, 4)
    torch.testing.assert_close(ds.batch()["counts"], 2 * once + third, atol=0, rtol=0)
    torch.testing.assert_close(ds.batch()["probs"].sum(-1), torch.ones(4, dtype=torch.float64), atol=1e-15, rtol=0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"criterion": "beauty"}, r"^criterion='beauty'; expected one of \['naturalness', 'closeness'\]"),
        ({"criterion": "closeness", "task": "reach"}, r"^task='reach'; expected one of \['contraction', 'expansion'\]"),
        ({"criterion": "closeness", "questions": [7]}, r"unknown question id 7.*\[0, 1, 2, 3\]"),
        (
            {"criterion": "closeness", "task": "contraction", "questions": [2]},
            "question 2 has task 'expansion', but task='contraction'",
        ),
        ({"criterion": "closeness", "participants": ["p9"]}, r"unknown participants \['p9'\]"),
        ({"criterion": "closeness", "questions": [2.7]}, r"question id 2\.7 is not an integer"),  # not truncated to 2
        ({"criterion": "closeness", "questions": [1, "2"]}, "question id '2' is not an integer"),
    ],
)
def test_bad_selection_lists_the_choices(data, kwargs, message):
    with pytest.raises(MetricLearnError, match=message):
        PreferenceDataset(data, **kwargs)


def test_selections_take_integer_scalars_and_their_messages_stay_short(data):
    assert PreferenceDataset(data, "naturalness", questions=[np.int64(3), torch.tensor(0)]).question_ids == [3, 0]
    for kwargs in (
        {"criterion": "x" * 100_000},
        {"criterion": "closeness", "questions": [10**40]},
        {"criterion": "closeness", "participants": [f"q{i}" for i in range(10_000)]},
    ):
        with pytest.raises(MetricLearnError) as info:
            PreferenceDataset(data, **kwargs)
        assert len(str(info.value)) < 1024, str(info.value)[:2000]


def test_questions_without_answers_are_refused_not_dropped(tmp_path):
    questions, responses, metadata = small_dataset()
    write_dataset(tmp_path / "ds", questions, responses[responses.question_id != 2], metadata)
    with pytest.raises(MetricLearnError, match=r"questions \[2\] have no answers for criterion 'naturalness'"):
        PreferenceDataset(load_dataset(tmp_path / "ds"), "naturalness")


def test_split_questions_folds_partition_the_questions():
    ids = list(range(10, 31))
    vals = [split_questions(ids, folds=4, fold=f, seed=3) for f in range(4)]
    assert sorted(q for _, val in vals for q in val) == ids  # every question validates exactly once
    for train, val in vals:
        assert sorted(train + val) == ids and not set(train) & set(val)
        assert len(val) in (5, 6)
    assert split_questions(ids, folds=4, fold=0, seed=3) == vals[0]
    assert split_questions(ids, folds=4, fold=0, seed=4) != vals[0]
    loo = [split_questions(ids, folds=len(ids), fold=f)[1] for f in range(len(ids))]
    assert sorted(q for val in loo for q in val) == ids and all(len(val) == 1 for val in loo)


def test_split_questions_val_fraction():
    train, val = split_questions(range(18), val_fraction=0.25, seed=1)
    assert len(val) == round(0.25 * 18) and sorted(train + val) == list(range(18))
    assert split_questions(range(18)) == (list(range(18)), [])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"val_fraction": 1.0}, r"val_fraction=1\.0"),
        ({"val_fraction": 0.01}, "gives 0 validation questions"),
        ({"folds": 3, "val_fraction": 0.5}, "use one of them"),
        ({"folds": 1, "fold": 0}, r"folds=1; expected an integer in 2\.\.18"),
        ({"folds": 3, "fold": 3}, r"fold=3; expected an integer in 0\.\.2"),
        ({"fold": 0}, "without folds"),
    ],
)
def test_split_questions_rejects_bad_settings(kwargs, message):
    with pytest.raises(MetricLearnError, match=message):
        split_questions(range(18), **kwargs)


def test_datamodule_full_batches(folder):
    dm = PreferenceDataModule(folder, "naturalness", task=None, folds=2, fold=1, seed=0)
    assert dm.robot_name == "planar3" and dm.data.m == 4
    (train,) = list(dm.train_dataloader())
    (val,) = list(dm.val_dataloader())
    assert train["choices"].shape == (len(dm.train_questions), 4, 3) and val["probs"].shape == (
        len(dm.val_questions),
        4,
    )
    assert sorted(train["question_id"].tolist() + val["question_id"].tolist()) == [0, 1, 2, 3]
    torch.testing.assert_close(train["counts"], dm.train_dataset.batch()["counts"], atol=0, rtol=0)


def test_datamodule_without_validation_trains_under_lightning(folder):
    dm = PreferenceDataModule(folder, "closeness", task="expansion")
    assert dm.val_dataset is None and dm.val_dataloader() == []
    seen = []

    class Probe(L.LightningModule):
        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros((), dtype=torch.float64))

        def training_step(self, batch, _):
            seen.append(batch["question_id"].tolist())
            return ((self.w - batch["probs"]) ** 2).sum()

        def configure_optimizers(self):
            return torch.optim.SGD(self.parameters(), lr=0.1)

    trainer = L.Trainer(
        max_epochs=2, logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False
    )
    trainer.fit(Probe(), dm)
    assert seen == [[2, 3], [2, 3]]  # one full batch per epoch


def test_question_selections_that_are_not_a_set_of_questions_are_refused(tmp_path):
    repo = Path(__file__).resolve().parents[1]
    data = load_dataset(repo / "datasets" / "planar3_sim")
    with pytest.raises(MetricLearnError, match="questions: id 0 is listed twice"):
        PreferenceDataset(data, "closeness", questions=[0, 0])
    with pytest.raises(MetricLearnError, match=r"questions=\[\] selects no question"):
        PreferenceDataset(data, "closeness", questions=[])
    with pytest.raises(
        MetricLearnError, match=r"expects the PreferenceData that load_dataset returns, got 'datasets/planar3_sim'"
    ):
        PreferenceDataset("datasets/planar3_sim", "closeness")
    with pytest.raises(MetricLearnError, match=r"dataset folder .*questions.csv' is a file; expected the folder"):
        load_dataset(repo / "datasets" / "planar3_sim" / "questions.csv")
