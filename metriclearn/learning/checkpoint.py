"""Metric checkpoints: the checksum they carry, its verification, and `load_metric` (no Lightning needed).

A checkpoint (``metric.ckpt``, written by Lightning with ``weights_only=True``) holds plain
types only: the learner's hyper-parameters (``metric``, ``dof``, ``continuous``,
``normalization``, ``metric_options``, ...), its state dict, whose ``metric.*`` entries are
the metric module's, and ``metriclearn_checksum``: ``"sha256:"`` and the SHA-256 of the
hyper-parameters (canonical JSON) and of every state-dict tensor (name, dtype, shape and raw
bytes, by sorted name), a plain string. `MetricLearner.on_save_checkpoint` adds it with
`add_checksum`. `load_metric` rebuilds the metric from the hyper-parameters and loads the
state dict; `MetricLearner.load_from_checkpoint(path, weights_only=True)` gives back the whole
learner. Both verify the checksum first (`read_checkpoint`), so a checkpoint loads exactly as
it was saved or not at all.

Anything else raises `MetricLearnError` naming the file and saying it is "damaged or not a
metriclearn checkpoint": a file truncated anywhere, a flipped bit, `torch.save` of a tensor or
of any other object, a text, empty or zip file renamed ``.ckpt``. The checksum is what catches
a flipped bit that torch would load without complaint: torch's zip reader does not check the
archive's CRC-32s, and the archive stores tensors uncompressed, so a flip in a tensor's bytes
(the parameters or the continuous mask) would otherwise load as a different M, and one in a
hyper-parameter (``lkj_eta``, a label such as ``criterion``) as a different learner.
Lightning's own bookkeeping in the file (epoch, loop state, its version, which Lightning
rewrites on loading) is not covered: `load_metric` does not read it, and a damaged version
string fails Lightning's loading, which `load_from_checkpoint` reports the same way.

A mixture run's folder (``metric=mixture``) has no checkpoint: `load_metric` on it, or on the
``metric.ckpt`` it lacks, is a MetricLearnError saying to read the components from its
``metrics.json``.

Checkpoints without a checksum (written before metriclearn recorded one; none were released)
are refused with that reason: retrain with ``metriclearn-train``.

>>> import tempfile, torch
>>> from metriclearn.model.metrics import Diagonal
>>> trained = Diagonal(3, continuous=[True, False, False])
>>> checkpoint = {"hyper_parameters": {"metric": "diagonal", "dof": 3, "continuous": [True, False, False],
...                                    "normalization": "frobenius", "metric_options": {}},
...               "state_dict": {f"metric.{k}": v for k, v in trained.state_dict().items()}}
>>> add_checksum(checkpoint)
>>> checkpoint["metriclearn_checksum"][:7]
'sha256:'
>>> with tempfile.TemporaryDirectory() as folder:
...     torch.save(checkpoint, f"{folder}/metric.ckpt")
...     metric = load_metric(f"{folder}/metric.ckpt")
>>> torch.equal(metric.matrix(), trained.matrix().detach())
True
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import pickle
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path

import torch

from metriclearn.errors import MetricLearnError
from metriclearn.learning.run_directory import CHECKPOINT_FILE, METRICS_FILE, PARTICIPANTS_FILE
from metriclearn.model.metrics import Metric, build_metric

__all__ = [
    "CHECKSUM_KEY",
    "DAMAGED",
    "add_checksum",
    "checksum",
    "load_metric",
    "read_checkpoint",
    "reading_checkpoint",
    "verify_checkpoint",
]

CHECKSUM_KEY = "metriclearn_checksum"
#: The words every refusal of a checkpoint's content contains.
DAMAGED = "damaged or not a metriclearn checkpoint"
# Lightning's keys (LightningModule.CHECKPOINT_HYPER_PARAMS_KEY and the module's state dict), and
# the learner's attribute that holds the metric.
_HYPER_PARAMETERS, _STATE_DICT, _PREFIX = "hyper_parameters", "state_dict", "metric."
_EXPECTED = (
    f"a metric.ckpt written by metriclearn-train: a torch file with '{_HYPER_PARAMETERS}' "
    f"(metric, dof, continuous, normalization, metric_options), '{_STATE_DICT}' ('{_PREFIX}*' entries) "
    f"and '{CHECKSUM_KEY}'"
)
_REASON_LIMIT = 200  # characters of an exception's text quoted in a refusal


def _tensor_bytes(tensor: torch.Tensor) -> bytes:
    """The raw bytes of a tensor's elements in C order, whatever its dtype or device."""
    return tensor.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes()


def checksum(hyper_parameters: Mapping[str, object], state_dict: Mapping[str, torch.Tensor]) -> str:
    """``"sha256:<hex>"`` of the hyper-parameters and the state dict's tensors.

    The hyper-parameters enter as JSON with sorted keys; each tensor, by sorted name, as a JSON
    header [name, dtype, shape, number of bytes] and its raw bytes, so that no two different
    contents share an encoding. Raises TypeError or ValueError for content that is not plain
    types and tensors.
    """
    digest = hashlib.sha256()

    def add(header: object, data: bytes = b"") -> None:
        text = json.dumps(header, sort_keys=True, allow_nan=True).encode()
        digest.update(len(text).to_bytes(8, "little") + text + data)

    add(dict(hyper_parameters))
    for name in sorted(state_dict):
        tensor = state_dict[name]
        if not isinstance(tensor, torch.Tensor):
            raise TypeError(f"state_dict entry {name!r} is a {type(tensor).__name__}, not a tensor")
        data = _tensor_bytes(tensor)
        add([name, str(tensor.dtype), list(tensor.shape), len(data)], data)
    return "sha256:" + digest.hexdigest()


def add_checksum(checkpoint: dict) -> None:
    """Store the `checksum` of the checkpoint's hyper-parameters and state dict in it, under CHECKSUM_KEY."""
    checkpoint[CHECKSUM_KEY] = checksum(checkpoint[_HYPER_PARAMETERS], checkpoint[_STATE_DICT])


def _damaged(file: str | Path, reason: str) -> MetricLearnError:
    if len(reason) > _REASON_LIMIT:
        reason = reason[: _REASON_LIMIT - 3] + "..."
    return MetricLearnError(f"checkpoint {str(file)!r} is {DAMAGED} ({reason}); expected {_EXPECTED}")


def _reason(exc: BaseException) -> str:
    # torch's refusal text for an unpickling failure is long and suggests weights_only=False; say what it means
    if isinstance(exc, pickle.UnpicklingError):
        return "not a torch file of plain types"
    return f"{type(exc).__name__}: {exc}"


@contextlib.contextmanager
def reading_checkpoint(file: str | Path, keep: tuple[type[Exception], ...] = ()) -> Iterator[None]:
    """Report any failure inside as the content of `file`, damaged; exceptions of the types in `keep` pass unchanged."""
    try:
        yield
    except keep:
        raise
    # unpickling arbitrary bytes can raise nearly anything (UnpicklingError, EOFError, RuntimeError,
    # UnicodeDecodeError, IndexError, TypeError, MemoryError, ...): each means the bytes are not a checkpoint
    except Exception as exc:
        raise _damaged(file, _reason(exc)) from None


def verify_checkpoint(checkpoint: object, file: str | Path) -> None:
    """Raise MetricLearnError naming `file` unless `checkpoint` carries the checksum of its own content."""
    if not isinstance(checkpoint, Mapping):
        raise _damaged(file, f"it holds a {type(checkpoint).__name__}, not a checkpoint's dict")
    missing = [key for key in (_HYPER_PARAMETERS, _STATE_DICT) if key not in checkpoint]
    if missing:
        raise _damaged(file, f"no {missing} in it")
    stored = checkpoint.get(CHECKSUM_KEY)
    if stored is None:
        raise _damaged(
            file,
            f"it carries no '{CHECKSUM_KEY}': written before metriclearn recorded one, "
            "or not by metriclearn; retrain it with metriclearn-train",
        )
    with reading_checkpoint(file):
        actual = checksum(checkpoint[_HYPER_PARAMETERS], checkpoint[_STATE_DICT])
    if actual != stored:
        raise _damaged(file, f"its content does not match the '{CHECKSUM_KEY}' it carries")


def _refuse_mixture_run(file: Path) -> None:
    """MetricLearnError when `file` is a mixture run's folder, or the metric.ckpt it does not have: a mixture has no
    single metric to load (metriclearn-train metric=mixture writes its components into metrics.json)."""
    folder = file if file.is_dir() else file.parent
    if file.is_file() or not (folder / METRICS_FILE).is_file():
        return
    try:
        record = json.loads((folder / METRICS_FILE).read_text())
    except (OSError, ValueError):
        return  # not a readable run record: the usual refusal below
    if isinstance(record, dict) and record.get("metric") == "mixture":
        raise MetricLearnError(
            f"{str(file)!r}: {str(folder)!r} holds a mixture run (metriclearn-train metric=mixture), which has no "
            f"single metric and no {CHECKPOINT_FILE}; read each component's M, beta and weight from {str(folder / METRICS_FILE)!r} "
            f"('components', 'weights') and the participants' classes from its {PARTICIPANTS_FILE}"
        )


def read_checkpoint(path: str | Path) -> dict:
    """The verified checkpoint dict at `path`, as ``torch.load(weights_only=True)`` reads it, on the CPU."""
    if not isinstance(path, (str, os.PathLike)):
        raise MetricLearnError(f"expected the path of a checkpoint file, got a {type(path).__name__}")
    file = Path(path)
    _refuse_mixture_run(file)
    if file.is_dir():
        raise MetricLearnError(
            f"checkpoint {str(file)!r} is a folder; expected {_EXPECTED} (a run folder holds it as metric.ckpt)"
        )
    if not file.is_file():
        raise MetricLearnError(f"checkpoint {str(file)!r} does not exist; expected {_EXPECTED}")
    try:
        handle = file.open("rb")
    except OSError as exc:
        raise MetricLearnError(f"checkpoint {str(file)!r} cannot be read ({exc.strerror})") from None
    # a damaged file can make torch warn about what it unpickles; the verdict is verify_checkpoint's
    with handle, reading_checkpoint(file), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        checkpoint = torch.load(handle, map_location="cpu", weights_only=True)
    verify_checkpoint(checkpoint, file)
    return checkpoint


def load_metric(path: str | Path) -> Metric:
    """The trained metric module saved at `path`, on the CPU, frozen (requires_grad False) so `matrix()` is a plain tensor.

    Call `.requires_grad_(True)` on it to fine-tune.
    """
    checkpoint = read_checkpoint(path)
    hp, state = checkpoint[_HYPER_PARAMETERS], checkpoint[_STATE_DICT]
    # intact (the checksum holds) but not a metric's: a checkpoint of something else
    with reading_checkpoint(path):
        metric = build_metric(hp["metric"], hp["dof"], hp["continuous"], hp["normalization"], **hp["metric_options"])
        metric.load_state_dict(
            {key.removeprefix(_PREFIX): value for key, value in state.items() if key.startswith(_PREFIX)}
        )
    return metric.requires_grad_(False).eval()
