"""Fault injection on checkpoints: every damaged or foreign file is one MetricLearnError, never a different M.

The checkpoint comes from the real save path (a Lightning fit, `Trainer.save_checkpoint`, which
calls `MetricLearner.on_save_checkpoint`). Each damaged copy is loaded with both loaders,
`load_metric` and `MetricLearner.load_from_checkpoint`: it is refused with a message that names
the file and says "damaged or not a metriclearn checkpoint", or it loads exactly the saved M
(a bit flip in Lightning's bookkeeping, which neither loader's M depends on).
"""

from __future__ import annotations

import functools
import io
import pickle
import random
import struct
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path

import lightning as L
import pytest
import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.checkpoint import CHECKSUM_KEY, DAMAGED, add_checksum, load_metric
from metriclearn.learning.lightning import PreferenceDataModule
from metriclearn.learning.lightning.learner import MetricLearner
from metriclearn.model.metrics import Metric

from simulated_datasets import single_thread

HPARAMS = dict(
    metric="full",
    dof=3,
    continuous=[True, False, False],
    normalization="free",
    metric_options={"lkj_eta": 2.0},
    joint_names=["shoulder", "elbow", "wrist"],
    robot="planar3",
    criterion="naturalness",
    task="contraction",
)


def _trainer(**arguments) -> L.Trainer:
    return L.Trainer(
        accelerator="cpu",
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        **arguments,
    )


@pytest.fixture(scope="module")
def datamodule(planar3_dataset) -> PreferenceDataModule:
    return PreferenceDataModule(planar3_dataset, "naturalness", "contraction", val_fraction=0.25, seed=0)


@pytest.fixture(scope="module")
def saved(datamodule, tmp_path_factory) -> tuple[Path, bytes, MetricLearner]:
    """A checkpoint written by the real save path: (its path, its bytes, the learner it saved)."""
    learner = MetricLearner(**HPARAMS)
    trainer = _trainer(max_epochs=1, limit_val_batches=0)
    with warnings.catch_warnings(), single_thread():
        warnings.simplefilter("ignore")  # Lightning's notices; one epoch, not converged: any trained M will do
        trainer.fit(learner, datamodule=datamodule)
    path = tmp_path_factory.mktemp("checkpoint") / "metric.ckpt"
    trainer.save_checkpoint(path, weights_only=True)
    return path, path.read_bytes(), learner


@functools.cache
def _saved_hyper_parameters() -> dict:
    return dict(MetricLearner(**HPARAMS).hparams)  # HPARAMS and the defaults, as the checkpoint saves them


def _from_lightning(path: Path) -> Metric:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. "produced with a newer Lightning" after a flip in its version string
        learner = MetricLearner.load_from_checkpoint(path, weights_only=True)
    assert dict(learner.hparams) == _saved_hyper_parameters()
    return learner.metric


LOADERS: dict[str, Callable[[Path], Metric]] = {"load_metric": load_metric, "load_from_checkpoint": _from_lightning}


def _same_metric(metric: Metric, reference: Metric) -> bool:
    """The same family, options and tensors, bit for bit (dtype and shape included)."""
    ours, theirs = metric.state_dict(), reference.state_dict()
    return (
        type(metric) is type(reference)
        and metric.normalization == reference.normalization
        and getattr(metric, "lkj_eta", None) == getattr(reference, "lkj_eta", None)
        and ours.keys() == theirs.keys()
        and all(ours[k].dtype == theirs[k].dtype and torch.equal(ours[k], theirs[k]) for k in ours)
    )


def _refused(load: Callable[[Path], Metric], path: Path) -> str:
    with pytest.raises(MetricLearnError) as info:
        load(path)
    message = str(info.value)
    assert DAMAGED in message and str(path) in message, message
    return message


def _refused_or_same(load: Callable[[Path], Metric], path: Path, reference: Metric) -> bool:
    """True when `path` is refused as damaged, False when it loads exactly `reference`; anything else fails."""
    try:
        metric = load(path)
    except MetricLearnError as exc:
        assert DAMAGED in str(exc) and str(path) in str(exc), str(exc)
        return True
    assert _same_metric(metric, reference), "a damaged checkpoint loaded a different M"
    return False


def _records(data: bytes) -> dict[str, range]:
    """The byte range of each zip record's (stored, uncompressed) content in the file."""
    ranges = {}
    for info in zipfile.ZipFile(io.BytesIO(data)).infolist():
        name_length, extra_length = struct.unpack_from("<HH", data, info.header_offset + 26)
        start = info.header_offset + 30 + name_length + extra_length
        assert info.compress_type == zipfile.ZIP_STORED
        ranges[info.filename] = range(start, start + info.compress_size)
    return ranges


def _write(path: Path, data: bytes) -> None:
    # a new file each time: ext4 flushes a file that is truncated and rewritten in place when it is closed
    # (auto_da_alloc), which makes thousands of rewrites slow
    path.unlink(missing_ok=True)
    path.write_bytes(data)


def _flipped(data: bytes, position: int, bit: int) -> bytes:
    return data[:position] + bytes([data[position] ^ (1 << bit)]) + data[position + 1 :]


def test_the_saved_checkpoint_carries_a_plain_checksum_and_loads_both_ways(saved):
    path, _, learner = saved
    checkpoint = torch.load(path, weights_only=True)
    assert isinstance(checkpoint[CHECKSUM_KEY], str) and checkpoint[CHECKSUM_KEY].startswith("sha256:")
    for load in LOADERS.values():
        assert _same_metric(load(path), learner.metric)
    assert torch.equal(load_metric(path).matrix(), learner.metric.matrix().detach())
    overridden = MetricLearner.load_from_checkpoint(
        path, weights_only=True, tolerance_change=1e-12
    )  # verified before Lightning's override
    assert overridden.hparams.tolerance_change == 1e-12 and _same_metric(overridden.metric, learner.metric)


@pytest.mark.parametrize("change", ["a parameter's last bit", "continuous", "lkj_eta", "a descriptive label"])
def test_content_that_disagrees_with_its_checksum_is_refused_and_a_new_checksum_makes_it_load(saved, tmp_path, change):
    """Rewritten through torch (a well-formed file): only the checksum can tell."""
    path, _, _ = saved
    checkpoint = torch.load(path, weights_only=True)
    if change == "a parameter's last bit":
        raw = checkpoint["state_dict"]["metric.raw_costs"]
        raw.view(torch.int64)[0] ^= 1  # the next float64 after or before: 2e-16 relative
    elif change == "continuous":  # the argument and the metric's mask alike: a coherent other M
        checkpoint["hyper_parameters"]["continuous"] = [True, True, False]
        checkpoint["state_dict"]["metric.continuous"] = torch.tensor([True, True, False])
    elif change == "lkj_eta":
        checkpoint["hyper_parameters"]["metric_options"] = {"lkj_eta": 3.0}
    else:
        checkpoint["hyper_parameters"]["criterion"] = "closeness"
    torch.save(checkpoint, tmp_path / "metric.ckpt")
    for load in LOADERS.values():
        message = _refused(load, tmp_path / "metric.ckpt")
        assert f"does not match the '{CHECKSUM_KEY}'" in message
    add_checksum(checkpoint)
    torch.save(checkpoint, tmp_path / "metric.ckpt")
    metric = load_metric(tmp_path / "metric.ckpt")
    if change == "a parameter's last bit":
        assert torch.equal(metric.raw_costs, raw)
    elif change == "continuous":
        assert metric.continuous.tolist() == [True, True, False]


def test_truncations_are_refused(saved, tmp_path):
    """Every length of the last 256 bytes (the zip's directory) and a dense seeded sample of the rest, the empty file
    included."""
    _, data, _ = saved
    rng = random.Random(0)
    ends = range(len(data) - 256, len(data))
    target = tmp_path / "metric.ckpt"
    for sizes, load in (
        ([0, *ends, *rng.sample(range(1, ends.start), 1000)], load_metric),
        ([*ends[-64:], *rng.sample(range(ends.start), 100)], _from_lightning),
    ):
        for size in sizes:
            _write(target, data[:size])
            _refused(load, target)


def test_bit_flips_are_refused_or_load_exactly_the_saved_metric(saved, tmp_path):
    """A seeded bit of every byte of the stored tensors (all of them M's: parameters and continuous masks, so each
    flip must be refused), of seeded bytes of the pickled hyper-parameters and of seeded bytes anywhere; with
    load_from_checkpoint too for the tensors and every fifth of the others (Lightning's own loading is slower)."""
    _, data, learner = saved
    tensors = [p for name, span in _records(data).items() if name.split("/")[-2:-1] == ["data"] for p in span]
    assert len(tensors) == 8 + 2 * 24 + 2 * 3  # log_scale, raw_costs, raw_correlations, the two continuous masks
    hyper_parameters = range(data.index(b"hyper_parameters"), data.index(CHECKSUM_KEY.encode()))
    rng = random.Random(0)
    positions = [*tensors, *rng.sample(hyper_parameters, 100), *rng.sample(range(len(data)), 100)]
    target = tmp_path / "metric.ckpt"
    for index, position in enumerate(positions):
        _write(target, _flipped(data, position, rng.randrange(8)))
        for name, load in LOADERS.items():
            if name == "load_metric" or index < len(tensors) or index % 5 == 0:
                assert _refused_or_same(load, target, learner.metric) or index >= len(tensors), position


def test_a_flip_in_a_stored_tensor_is_what_torch_itself_loads_silently(saved, tmp_path):
    """Why the checksum: torch reads the archive without checking its CRC-32s, so the flip gives another tensor."""
    _, data, learner = saved
    stored = learner.metric.raw_costs.detach().numpy().tobytes()
    assert data.count(stored) == 1
    target = tmp_path / "metric.ckpt"
    target.write_bytes(_flipped(data, data.find(stored) + 7, 6))  # an exponent bit of raw_costs[0]
    raw = torch.load(target, weights_only=True)["state_dict"]["metric.raw_costs"]
    assert not torch.equal(raw, learner.metric.raw_costs.detach())
    for load in LOADERS.values():
        _refused(load, target)


def _zip_of_a_text(path: Path, *_) -> None:
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("notes.txt", "not a checkpoint")


#: Files renamed .ckpt, each written from (path, the checkpoint without its checksum, the learner).
FOREIGN: dict[str, Callable[[Path, dict, MetricLearner], None]] = {
    "torch.save(tensor)": lambda path, *_: torch.save(torch.eye(3, dtype=torch.float64), path),
    "torch.save(state_dict)": lambda path, _, learner: torch.save(learner.state_dict(), path),
    "torch.save(list)": lambda path, *_: torch.save([1, 2, 3], path),
    "text": lambda path, *_: path.write_text("metric: full\ndof: 3\n"),
    "empty": lambda path, *_: path.write_bytes(b""),
    "zip of a text": _zip_of_a_text,
    "plain pickle": lambda path, unchecked, _: path.write_bytes(pickle.dumps(unchecked, protocol=2)),
    "without a checksum": lambda path, unchecked, _: torch.save(unchecked, path),
    "checksum not a string": lambda path, unchecked, _: torch.save({**unchecked, CHECKSUM_KEY: 3}, path),
}


@pytest.mark.parametrize("kind", list(FOREIGN))
def test_other_files_renamed_ckpt_are_refused(saved, tmp_path, kind):
    checkpoint = torch.load(saved[0], weights_only=True)
    path = tmp_path / "metric.ckpt"
    FOREIGN[kind](path, {k: v for k, v in checkpoint.items() if k != CHECKSUM_KEY}, saved[2])
    for load in LOADERS.values():
        message = _refused(load, path)
        assert len(message) < 1024
        if kind == "without a checksum":
            assert f"no '{CHECKSUM_KEY}'" in message and "retrain" in message


def test_the_trainers_ckpt_path_route_verifies_the_checksum_too(saved, datamodule, tmp_path):
    path, _, _ = saved
    checkpoint = torch.load(path, weights_only=True)
    checkpoint["state_dict"]["metric.raw_correlations"] += 0.25
    torch.save(checkpoint, tmp_path / "tampered.ckpt")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _trainer().validate(MetricLearner(**HPARAMS), datamodule=datamodule, ckpt_path=path, verbose=False)
        with pytest.raises(MetricLearnError, match=rf"tampered\.ckpt' is {DAMAGED} \(its content does not match"):
            _trainer().validate(
                MetricLearner(**HPARAMS), datamodule=datamodule, ckpt_path=tmp_path / "tampered.ckpt", verbose=False
            )


def test_a_folder_given_as_a_checkpoint_is_named_a_folder(tmp_path):
    from metriclearn.learning.checkpoint import read_checkpoint

    with pytest.raises(MetricLearnError, match=r"checkpoint .* is a folder; expected .*metric.ckpt"):
        read_checkpoint(tmp_path)
