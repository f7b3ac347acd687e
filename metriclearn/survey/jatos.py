"""The survey as a JATOS study, and the answers JATOS collected read back.

JATOS (https://www.jatos.org) is the common host of jsPsych studies. `build_jatos` writes a
study archive (``.jzip``) that JATOS 3.8-3.10 imports (Study → Import study): a zip of exactly
two top-level entries, the study's ``.jas`` record (``{"version": "3", "data": {...}}``, the
study and its one component, ``index.html``) and its assets folder
``metriclearn_<first 12 hex digits of questions.csv's SHA-256>/`` holding the site of
`metriclearn.survey.site` in ``jatos`` mode. The study and component UUIDs derive from that
SHA-256, so importing a rebuilt archive of the same questions updates the same study. The page
takes the participant id from the study link's query parameter (the config's
``participant_parameter``, e.g. ``PROLIFIC_PID``), else JATOS's worker id, and at the end
submits the answers file, one line of JSON, as the component's result data.

`jatos_results(path)` reads what a researcher exports from JATOS: a results archive (``.zip``
or ``.jrzip``: ``study_result_<id>/comp-result_<id>/data.txt`` entries, a leading ``/`` in
JATOS 3.8.1's, ``metadata.json`` and uploaded ``files/`` not read) or the plain-text "data
only" export (``.txt``: one result per line). ``metriclearn-survey import`` takes either.

>>> JAS_VERSION, sorted(_component("abc"))
('3', ['active', 'comments', 'htmlFilePath', 'jsonData', 'reloadable', 'title', 'uuid'])
"""

from __future__ import annotations

import json
import re
import uuid
import zipfile
from pathlib import Path
from typing import Any

from metriclearn.data import load_dataset
from metriclearn.errors import MetricLearnError
from metriclearn.survey.config import load_config
from metriclearn.survey.site import site_files
from metriclearn.survey.stimuli import read_manifest

__all__ = ["ARCHIVES", "JAS_VERSION", "TEXT_EXPORTS", "build_jatos", "jatos_results", "study_record"]

#: Study.SERIAL_VERSION of JATOS 3.8-3.10, written as JATOS writes it (a string).
JAS_VERSION = "3"
#: The namespace of the study's and component's name-based UUIDs (uuid5 of questions.csv's SHA-256).
NAMESPACE = uuid.UUID("6f0a2a7e-3c1d-5b8e-9a47-2b1c0d9e8f31")
#: A results archive's data entries; JATOS 3.8.1 wrote them with a leading "/".
DATA_ENTRY = re.compile(r"/?study_result_(\d+)/comp-result_(\d+)/data\.txt")
#: JATOS's default jatos.resultData.maxSize: no result it stores is larger.
MAX_RESULT_BYTES = 5 * 1024 * 1024
ARCHIVES, TEXT_EXPORTS = (".zip", ".jrzip"), (".txt",)
#: A fixed time stamp for every zip entry, so that the archive's bytes depend only on the survey.
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def _component(digest: str) -> dict[str, Any]:
    return {
        "uuid": str(uuid.uuid5(NAMESPACE, f"{digest}/survey")),
        "title": "metriclearn survey",
        "htmlFilePath": "index.html",
        "reloadable": True,
        "active": True,
        "comments": "",
        "jsonData": None,
    }


def study_record(config: dict[str, Any], digest: str, folder: str, dataset: str) -> dict[str, Any]:
    """The .jas file's content: the study (title from the config, no HTML, as JATOS requires) and its component."""
    title = config["title"]
    if "<" in title or ">" in title or len(title) > 255:
        raise MetricLearnError(
            f"survey config: 'title' {title[:60]!r} cannot be a JATOS study's title; expected plain "
            "text of at most 255 characters (JATOS refuses HTML there)"
        )
    study = {
        "uuid": str(uuid.uuid5(NAMESPACE, digest)),
        "title": title,
        "description": f"metriclearn survey of {dataset} (questions.csv SHA-256 {digest})",
        "groupStudy": False,
        "linearStudy": False,
        "allowPreview": False,
        "dirName": folder,
        "comments": "",
        "jsonData": None,
        "endRedirectUrl": None,
        "componentList": [_component(digest)],
        "batchList": [],
    }
    return {"version": JAS_VERSION, "data": study}


def build_jatos(
    dataset_dir: str | Path, out: str | Path, config_path: str | Path | None = None, overwrite: bool = False
) -> Path:
    """Write the JATOS study archive of a dataset's survey to `out` (a ``.jzip`` path); returns it."""
    out = Path(out)
    if out.suffix != ".jzip":
        raise MetricLearnError(
            f"--out {str(out)!r}: a JATOS study archive is a .jzip file; expected e.g. --out study.jzip"
        )
    if out.exists() and not overwrite:
        raise MetricLearnError(f"{out}: already exists; choose a new file or pass --overwrite")
    if out.is_dir():
        raise MetricLearnError(f"{out}: is a folder; expected the path of a .jzip file")
    config = load_config(config_path, load_dataset(dataset_dir).criteria)
    digest = read_manifest(dataset_dir)["questions_sha256"]
    folder = f"metriclearn_{digest[:12]}"
    record = study_record(config, digest, folder, Path(dataset_dir).name)
    files = site_files(dataset_dir, config, "jatos")
    out.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(
            zipfile.ZipInfo(f"{folder}.jas", ZIP_TIME),
            json.dumps(record, indent=1).encode("utf-8"),
            compress_type=zipfile.ZIP_DEFLATED,
        )
        for name in sorted(files):  # file entries only, no folders: as JATOS writes its own archives
            archive.writestr(
                zipfile.ZipInfo(f"{folder}/{name}", ZIP_TIME), files[name], compress_type=zipfile.ZIP_DEFLATED
            )
    return out


def _archive_results(path: Path) -> list[tuple[str, str]]:
    with zipfile.ZipFile(path) as archive:
        entries = sorted(
            (info for info in archive.infolist() if DATA_ENTRY.fullmatch(info.filename)),
            key=lambda info: tuple(int(x) for x in DATA_ENTRY.fullmatch(info.filename).groups()),
        )
        if not entries:
            raise MetricLearnError(
                f"{path}: no study_result_<id>/comp-result_<id>/data.txt in it; expected a JATOS "
                "results archive (Export Results: JATOS Results Archive, or Data only as ZIP)"
            )
        results = []
        for info in entries:
            where = f"{path}: {info.filename.lstrip('/')}"
            if info.file_size > MAX_RESULT_BYTES:
                raise MetricLearnError(
                    f"{where}: {info.file_size} bytes, more than a JATOS result holds "
                    f"({MAX_RESULT_BYTES}); expected the answers of one participant"
                )
            results.append((where, _text(where, archive.read(info))))
    return results


def _text(where: str, raw: bytes) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MetricLearnError(
            f"{where}: not UTF-8 text ({exc}); expected the answers the survey page submitted"
        ) from None


def jatos_results(path: str | Path) -> list[tuple[str, str]]:
    """Every result in a JATOS export, as (where: the file and entry or line, text), in JATOS's result order."""
    path = Path(path)
    if not path.is_file():
        raise MetricLearnError(
            f"JATOS export {str(path)!r} does not exist; expected a results archive (.zip, .jrzip) "
            "or a plain-text data export (.txt)"
        )
    if path.suffix in ARCHIVES:
        if not zipfile.is_zipfile(path):
            raise MetricLearnError(f"{path}: not a zip file; expected a JATOS results archive")
        return _archive_results(path)
    if path.suffix not in TEXT_EXPORTS:
        raise MetricLearnError(f"{path}: not a JATOS export; expected a .zip, .jrzip or .txt file")
    lines = _text(str(path), path.read_bytes()).splitlines()
    results = [(f"{path}, line {n}", line) for n, line in enumerate(lines, start=1) if line.strip()]
    if not results:
        raise MetricLearnError(f"{path}: holds no result; expected one participant's answers per line")
    return results
