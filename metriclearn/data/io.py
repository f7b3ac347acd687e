"""Reading and writing preference datasets: `load_dataset`, `write_dataset`, `PreferenceData`.

Both directions go through the same validation (`metriclearn.data.metadata_checks`,
`metriclearn.data.validate`), so the writer cannot produce a folder the loader rejects. Files are UTF-8 both ways (a leading byte-order mark, as
Excel's "CSV UTF-8" writes, is allowed).

>>> data = load_dataset("datasets/planar3_sim")
>>> data.robot, data.dof, data.m, data.criteria[0], len(data.questions)
('planar3', 3, 4, 'naturalness', 36)
"""

from __future__ import annotations

import codecs
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import torch
import yaml

from metriclearn.data import format as fmt
from metriclearn.data.metadata_checks import validate_metadata
from metriclearn.data.quoting import location
from metriclearn.data.simulated_groups import validate_groups
from metriclearn.data.validate import validate_questions, validate_responses
from metriclearn.errors import MetricLearnError

__all__ = ["PreferenceData", "load_dataset", "write_dataset", "read_table", "read_text"]


@dataclass(frozen=True)
class PreferenceData:
    """A validated dataset. `questions` and `responses` are typed DataFrames in the file schema
    (question_id, choice int64; participant_id, criterion, robot, task str; the rest float64)."""

    path: Path
    robot: str
    dof: int
    m: int
    criteria: tuple[str, ...]
    joint_names: tuple[str, ...]
    workspace_dim: int
    questions: pd.DataFrame
    responses: pd.DataFrame
    metadata: dict[str, Any]

    def tensors(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """targets (n, workspace_dim), starts (n, d), choices (n, m, d) in questions' row order."""
        return fmt.question_tensors(self.questions, self.joint_names, self.m, self.workspace_dim)


def read_text(path: Path, table: bool) -> str:
    """A dataset file's text, UTF-8 (with or without a byte-order mark); another encoding raises, naming the
    line (as `location` does for a table) and the position of the first byte that is not UTF-8."""
    data = path.read_bytes()
    start = len(codecs.BOM_UTF8) if data.startswith(codecs.BOM_UTF8) else 0
    try:
        return data[start:].decode("utf-8")
    except UnicodeDecodeError as exc:
        offset = start + exc.start
    line_start = data.rfind(b"\n", 0, offset) + 1
    line = data.count(b"\n", 0, offset) + 1
    where = location(str(path), line - 2) if table else f"{path}, line {line}"
    before = data[line_start:offset].decode("utf-8", errors="replace")[-30:]
    raise MetricLearnError(
        f"{where}, byte {offset - line_start + 1} of the line (byte {offset} of the file): byte 0x{data[offset]:02x} "
        f"after {before!r} is not UTF-8; the file is in another encoding, such as a latin-1 or Windows-1252 "
        "export from a spreadsheet: save it as UTF-8 (in Excel: 'CSV UTF-8')"
    )


def read_table(text: str, label: str) -> pd.DataFrame:
    """A CSV's text as text cells with its header as columns; blank lines are kept as (empty) rows so
    that row numbers match the file and nothing is skipped unnoticed."""
    try:
        raw = pd.read_csv(
            io.StringIO(text), header=None, dtype=str, keep_default_na=False, na_filter=False, skip_blank_lines=False
        )
    except pd.errors.EmptyDataError:
        raise MetricLearnError(f"{label}: the file is empty; expected a header line and data rows") from None
    except pd.errors.ParserError as exc:
        raise MetricLearnError(
            f"{label}: not a valid CSV table ({str(exc).strip()}); every line needs as many fields as the header"
        ) from None
    table = raw.iloc[1:].reset_index(drop=True)
    table.columns = list(raw.iloc[0])
    return table


def _assemble(folder: Path, metadata: Any, questions_raw: pd.DataFrame, responses_raw: pd.DataFrame) -> PreferenceData:
    meta_label = str(folder / fmt.METADATA_FILE)
    robot = validate_metadata(meta_label, metadata)
    m = metadata["m"]
    questions_label = str(folder / fmt.QUESTIONS_FILE)
    questions = validate_questions(questions_label, questions_raw, robot, m)
    responses = validate_responses(str(folder / fmt.RESPONSES_FILE), responses_raw, questions, metadata["criteria"], m)
    validate_groups(meta_label, metadata, questions)
    return PreferenceData(
        path=folder,
        robot=robot.name,
        dof=robot.dof,
        m=m,
        criteria=tuple(metadata["criteria"]),
        joint_names=robot.joint_names,
        workspace_dim=robot.workspace_dim,
        questions=questions,
        responses=responses,
        metadata=dict(metadata),
    )


def _parse_yaml(text: str) -> Any:
    # libyaml's safe loader, where PyYAML has it: much faster than the pure-Python one on the metadata files.
    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


def _read_metadata(path: Path) -> Any:
    text = read_text(path, table=False)
    try:
        return _parse_yaml(text)
    except yaml.YAMLError as exc:
        raise MetricLearnError(f"{path}: not valid YAML ({str(exc)[:400]})") from None


def load_dataset(path: str | Path) -> PreferenceData:
    """Load and validate a dataset folder (questions.csv, responses.csv, metadata.yaml).

    Raises MetricLearnError for the first problem, naming the file, line and column.
    """
    folder = Path(path)
    if folder.is_file():
        raise MetricLearnError(
            f"dataset folder {str(path)!r} is a file; expected the folder that holds "
            f"{fmt.QUESTIONS_FILE}, {fmt.RESPONSES_FILE} and {fmt.METADATA_FILE}"
        )
    if not folder.is_dir():
        raise MetricLearnError(
            f"dataset folder {str(path)!r} does not exist; expected a folder with "
            f"{fmt.QUESTIONS_FILE}, {fmt.RESPONSES_FILE} and {fmt.METADATA_FILE}"
        )
    for name in (fmt.METADATA_FILE, fmt.QUESTIONS_FILE, fmt.RESPONSES_FILE):
        if not (folder / name).is_file():
            raise MetricLearnError(
                f"{folder / name}: missing; a dataset folder needs "
                f"{fmt.QUESTIONS_FILE}, {fmt.RESPONSES_FILE} and {fmt.METADATA_FILE}"
            )
    metadata = _read_metadata(folder / fmt.METADATA_FILE)
    questions, responses = (
        read_table(read_text(folder / name, table=True), str(folder / name))
        for name in (fmt.QUESTIONS_FILE, fmt.RESPONSES_FILE)
    )
    return _assemble(folder, metadata, questions, responses)


def write_dataset(
    path: str | Path,
    questions: pd.DataFrame,
    responses: pd.DataFrame,
    metadata: dict[str, Any],
    overwrite: bool = False,
) -> PreferenceData:
    """Validate, then write a dataset folder; returns what `load_dataset(path)` will return.

    Floats are written with `repr` precision, so they read back bit-for-bit. Nothing is
    written when validation fails; existing files are replaced only with overwrite=True.
    """
    folder = Path(path)
    try:
        meta_text = yaml.safe_dump(metadata, sort_keys=False, allow_unicode=True, default_flow_style=None, width=120)
    except yaml.representer.RepresenterError as exc:
        raise MetricLearnError(
            f"{folder / fmt.METADATA_FILE}: metadata must hold plain YAML values "
            f"(str, int, float, bool, list, dict), not {exc.args[1]!r}"
        ) from None
    texts = {
        fmt.QUESTIONS_FILE: questions.to_csv(index=False, lineterminator="\n"),
        fmt.RESPONSES_FILE: responses.to_csv(index=False, lineterminator="\n"),
        fmt.METADATA_FILE: meta_text,
    }
    data = _assemble(
        folder,
        _parse_yaml(meta_text),
        read_table(texts[fmt.QUESTIONS_FILE], str(folder / fmt.QUESTIONS_FILE)),
        read_table(texts[fmt.RESPONSES_FILE], str(folder / fmt.RESPONSES_FILE)),
    )
    existing = [name for name in texts if (folder / name).exists()]
    if existing and not overwrite:
        raise MetricLearnError(f"{folder}: already holds {existing}; pass overwrite=True to replace them")
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in texts.items():
        (folder / name).write_text(text, encoding="utf-8")
    return data
