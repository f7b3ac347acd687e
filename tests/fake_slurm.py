"""A stand-in for SLURM's sbatch, srun and sacct on this machine, so a sweep through hydra/launcher=cluster runs.

`install(folder)` writes the three commands into ``folder/bin`` (put it first on PATH) and
returns that folder. What each does, no more than the submitit launcher needs:

- ``sbatch SCRIPT`` copies the batch script to ``folder/sbatch_<job id>.sh`` (for the test to
  read its ``#SBATCH`` lines), prints ``Submitted batch job <id>`` and, in the background,
  runs the script once per task of its ``--array=0-N``, all at once, with the variables a
  SLURM array task has (job and array ids, job name, node list, one task on one node);
- ``srun [--opt value ...] COMMAND`` runs COMMAND as the job step's one task, its output and
  errors into the ``--output`` and ``--error`` files (``%A %a %j %t`` filled in as SLURM does);
- ``sacct`` knows no job (submitit then waits for the job's result file, as it does on a
  cluster whose accounting lags).

It never queues, limits resources or requeues: the test checks the script's requests, the
jobs' results and their folders, not a scheduler.
"""

from __future__ import annotations

import stat
import sys
from pathlib import Path

__all__ = ["install"]

_SBATCH = """
import os, re, shutil, subprocess, sys
from pathlib import Path

record = Path(__file__).resolve().parents[1]
if sys.argv[1] == "--run":  # the background part: the array's tasks, all at once
    job_id, script = sys.argv[2], sys.argv[3]
    text = Path(script).read_text()
    array = re.search(r"^#SBATCH --array=0-(\\d+)", text, re.M)
    name = re.search(r"^#SBATCH --job-name=(.*)$", text, re.M)
    tasks = []
    for task in range(int(array.group(1)) + 1 if array else 1):
        env = {**os.environ, "SLURM_JOB_ID": str(int(job_id) + 1 + task), "SLURM_JOB_NAME": name.group(1) if name else "job",
               "SLURM_JOB_NUM_NODES": "1", "SLURM_JOB_NODELIST": "localhost", "SLURM_NTASKS": "1"}
        if array:
            env.update(SLURM_ARRAY_JOB_ID=job_id, SLURM_ARRAY_TASK_ID=str(task))
        else:
            env["SLURM_JOB_ID"] = job_id
        tasks.append(subprocess.Popen(["bash", script], env=env))
    sys.exit(max(task.wait() for task in tasks))
job_id = str(1000 * (1 + len(list(record.glob("sbatch_*.sh")))))
copy = record / f"sbatch_{job_id}.sh"
shutil.copy(sys.argv[-1], copy)
with open(record / f"sbatch_{job_id}.log", "w") as log:
    subprocess.Popen([sys.executable, __file__, "--run", job_id, str(copy)], stdout=log, stderr=log, start_new_session=True)
print(f"Submitted batch job {job_id}")
"""

_SRUN = """
import os, sys

args, files = sys.argv[1:], {}
while args and args[0].startswith("--"):
    flag = args.pop(0)
    if flag in ("--output", "--error"):
        files[flag] = args.pop(0)
fill = {"%A": os.environ.get("SLURM_ARRAY_JOB_ID", ""), "%a": os.environ.get("SLURM_ARRAY_TASK_ID", ""),
        "%j": os.environ["SLURM_JOB_ID"], "%t": "0"}
for flag, fd in (("--output", 1), ("--error", 2)):
    if flag in files:
        path = files[flag]
        for pattern, value in fill.items():
            path = path.replace(pattern, value)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644), fd)
os.environ.update(SLURM_PROCID="0", SLURM_LOCALID="0", SLURM_NODEID="0", SLURM_STEP_ID="0")
os.execvp(args[0], args)
"""

_SACCT = """
"""


def install(folder: Path) -> Path:
    """Write fake sbatch, srun and sacct into folder/bin (run by this Python); return folder/bin."""
    bin_folder = folder / "bin"
    bin_folder.mkdir(parents=True, exist_ok=True)
    for name, body in (("sbatch", _SBATCH), ("srun", _SRUN), ("sacct", _SACCT)):
        path = bin_folder / name
        path.write_text(f"#!{sys.executable}\n{body.lstrip()}")
        path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return bin_folder
