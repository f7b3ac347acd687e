"""Run directories that cannot mix: one `metriclearn-train` run per folder, its results written atomically.

A folder *holds a run* when it has a run's result (``metrics.json``, ``metric.ckpt``, a mixture
run's ``participants.csv``, ``tensorboard/``) or a lock file, ``.metriclearn.lock``. A run `claim`s its folder before it
writes anything and keeps the claim until it has written ``metrics.json``:

- the lock file holds the run's pid and an ``fcntl.flock`` that the kernel drops when the
  process ends, however it ends; a lock whose flock can be taken is *stale*: its run was killed;
- it is created already locked (a locked temporary file hard-linked to its name, which fails if
  the name exists), so nobody sees it unlocked, and two runs racing for one folder cannot both
  hold it;
- a folder that holds a finished or a killed run is refused unless ``overwrite`` is true, which
  removes that run's results first (and never takes a live run's lock).

A run writes its results atomically (`metriclearn.learning.durable_files.write_atomic`), so a
reader (or a killed run) sees the old file or the whole new one, never a part.

>>> import tempfile
>>> from metriclearn.learning.durable_files import write_atomic
>>> with tempfile.TemporaryDirectory() as folder:
...     with claim(folder) as run:
...         write_atomic(Path(folder) / "metrics.json", lambda path: path.write_text("{}"))
...     try:
...         claim(folder)
...     except MetricLearnError as error:
...         print(str(error).split(";")[0].replace(folder, "<folder>"))
run directory '<folder>' already holds a run (metrics.json)
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import tempfile
from pathlib import Path

from metriclearn.errors import MetricLearnError
from metriclearn.learning.durable_files import TEMPORARY

__all__ = [
    "CHECKPOINT_FILE",
    "EVALUATION_FILES",
    "job_folder_name",
    "LOCK_FILE",
    "METRICS_FILE",
    "PARTICIPANTS_FILE",
    "RUN_FILES",
    "RunClaim",
    "claim",
    "hold",
    "lock_state",
    "runs_under",
    "take_held",
]

METRICS_FILE = "metrics.json"
CHECKPOINT_FILE = "metric.ckpt"
PARTICIPANTS_FILE = "participants.csv"  # a mixture run's posterior classes (metriclearn-train metric=mixture)
LOCK_FILE = ".metriclearn.lock"
# what a metriclearn-evaluate run leaves besides metrics.json (metriclearn/cli/evaluate.py)
EVALUATION_FILES = (
    "cv.json",
    "bootstrap.json",
    "replicates.csv",
    "intervals.csv",
    "claims.csv",
    "intervals.png",
    "recovery.csv",
    "recovery.png",
)
# what a run leaves in its folder (the TensorBoard logger's folder is conf/logger/tensorboard.yaml's name)
RUN_FILES = (METRICS_FILE, CHECKPOINT_FILE, PARTICIPANTS_FILE, "tensorboard", *EVALUATION_FILES)


def _read_pid(fd: int) -> str:
    return os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


def _create_locked(path: Path) -> int | None:
    """A new lock file at `path`, flock-held, with this pid; None when another process created one first."""
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f"{LOCK_FILE}.")
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.link(temporary, path)  # atomic and exclusive, like O_CREAT | O_EXCL, but of a file already locked
    except FileExistsError:
        os.close(fd)
        return None
    finally:
        os.unlink(temporary)
    return fd


def _acquire(folder: Path) -> tuple[int, str | None]:
    """Hold `folder`'s lock: (its fd, the pid of a killed run whose stale lock was taken over, or None)."""
    path = folder / LOCK_FILE
    while True:
        try:
            fd = os.open(path, os.O_RDWR)
        except FileNotFoundError:
            fd = _create_locked(path)
            if fd is None:  # another run created it in between: look at that one
                continue
            return fd, None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _read_pid(fd)
            os.close(fd)
            raise MetricLearnError(
                f"run directory {str(folder)!r} is in use by a running metriclearn-train (pid {pid}, lock file {LOCK_FILE}); "
                "wait for it to end or choose another output directory (hydra.run.dir)"
            ) from None
        if _same_file(fd, path):
            return fd, _read_pid(fd)
        os.close(fd)  # its run ended and removed it after we opened it: look again


class RunClaim:
    """This process's hold on a run folder (from `claim`); `release()` (or leaving the `with` block) gives it up."""

    def __init__(self, folder: Path, fd: int):
        self.folder, self._fd = folder, fd

    def release(self, keep_lock_file: bool = False) -> None:
        """Give up the folder; `keep_lock_file` leaves the (then stale) lock file as the mark of an incomplete run."""
        if self._fd is None:
            return
        if not keep_lock_file:
            (self.folder / LOCK_FILE).unlink(missing_ok=True)  # before the flock goes: nobody takes a removed file
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> RunClaim:
        return self

    def __exit__(self, *exc_info) -> None:
        self.release()


# what makes a folder hold a run, besides its lock file
_RUN_MARKS = (*RUN_FILES, *(TEMPORARY.format(name) for name in (METRICS_FILE, CHECKPOINT_FILE)))


def _present(folder: Path) -> list[str]:
    return [name for name in _RUN_MARKS if (folder / name).exists()]


#: Characters a job folder's name keeps from its overrides; a "/" (a path in a value) would nest folders.
_UNSAFE_IN_NAME = re.compile(r"[/\\\0]")
JOB_NAME_LENGTH = 120


def job_folder_name(number: int | str, overrides: str) -> str:
    """A sweep job's folder: its number, then what it overrides (Hydra's ``override_dirname``), so that TensorBoard's
    runs and a sweep's folders read ``3-criterion=closeness,metric=full``; the number keeps names unique and in
    launch order, "/" in a value becomes "_", and a long name is cut to JOB_NAME_LENGTH characters.

    >>> job_folder_name(3, "criterion=closeness,dataset.path=/data/x,metric=full")
    '3-criterion=closeness,dataset.path=_data_x,metric=full'
    """
    name = _UNSAFE_IN_NAME.sub("_", str(overrides))[:JOB_NAME_LENGTH]
    return f"{number}-{name}" if name else str(number)


def runs_under(root: str | Path) -> list[Path]:
    """The folders under `root` (itself included) that hold a run, as `claim` sees one: results or a lock file."""
    return sorted({mark.parent for name in (*_RUN_MARKS, LOCK_FILE) for mark in Path(root).rglob(name)})


def claim(folder: str | Path, overwrite: bool = False, resume: bool = False) -> RunClaim:
    """Claim `folder` (created if missing) for a new run; MetricLearnError naming it if it is in use or holds a run.

    With `overwrite`, a finished or killed run's results are removed instead (a running one is
    still refused). With `resume`, an unfinished run's files (no metrics.json: killed, or ended
    by an error) are kept for the new run to go on from; a finished one is still refused.
    """
    if overwrite and resume:
        raise MetricLearnError("overwrite=true and resume=true both given; use one of them")
    folder = Path(os.path.abspath(folder))
    folder.mkdir(parents=True, exist_ok=True)
    fd, killed = _acquire(folder)
    run = RunClaim(folder, fd)
    try:
        present = _present(folder)
        if resume and METRICS_FILE not in present:
            present = []  # an unfinished run's files stay: the resumed run goes on from them
        elif (killed is not None or present) and not overwrite:
            held = (
                f"an incomplete run: its process (pid {killed}) ended without writing {METRICS_FILE} "
                f"(stale lock file {LOCK_FILE})"
                if killed is not None
                else f"a run ({', '.join(present)})"
            )
            resumable = ", resume=true to go on from it (metriclearn-evaluate)" if METRICS_FILE not in present else ""
            raise MetricLearnError(
                f"run directory {str(folder)!r} already holds {held}; pass overwrite=true to replace it"
                f"{resumable}, or choose another output directory (hydra.run.dir)"
            )
        for name in present:  # metrics.json first: a run killed while this removes never looks finished
            path = folder / name
            shutil.rmtree(path) if path.is_dir() else path.unlink()
        if killed is not None:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    except BaseException:
        run.release(keep_lock_file=killed is not None)  # a killed run's stale lock stays its mark
        raise
    return run


def lock_state(folder: str | Path) -> tuple[str, str] | None:
    """(``"running"`` or ``"stale"``, pid) of `folder`'s lock file; None without one. Takes nothing."""
    path = Path(folder) / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        pid = _read_pid(fd)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return "running", pid
        return "stale", pid
    finally:
        os.close(fd)  # also drops the shared flock taken to look


# claims taken by the command line before Hydra writes into the run folder, for the run to take over
_held: dict[Path, RunClaim] = {}


def hold(run: RunClaim) -> RunClaim:
    """Keep `run` for `take_held` (the CLI claims a folder before Hydra writes its .hydra/ into it)."""
    _held[run.folder] = run
    return run


def take_held(folder: str | Path) -> RunClaim | None:
    """The claim on `folder` kept by `hold`, now the caller's; None without one."""
    return _held.pop(Path(os.path.abspath(folder)), None)
