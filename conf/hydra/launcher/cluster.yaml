# hydra/launcher=cluster: a sweep as a SLURM job array, one array task per run, through the submitit
# launcher's own config (submitit_slurm) with the keys a cluster user sets. Every key can be overridden
# on the command line (hydra.launcher.partition=gpu); the plugin's other keys (qos, constraint, exclude,
# gres, mem_per_cpu, ...) are in hydra_plugins/hydra_submitit_launcher/config.py. Not named
# submitit_slurm.yaml: a file with the plugin's config name would be matched against its schema, which
# Hydra deprecates (the same reason conf/ has no joblib.yaml).
#   metriclearn-train -m criterion=naturalness,similarity hydra/launcher=cluster \
#     hydra.launcher.partition=cpu hydra.launcher.account=my_lab
defaults:
  - submitit_slurm
  - _self_

partition: null           # the cluster's partition (sbatch --partition); null: the cluster's default
account: null             # the allocation to charge (sbatch --account), where the cluster needs one
timeout_min: 10           # a run takes seconds (one fit plus ~5 s of imports); the margin is for a slow shared file system
cpus_per_task: 1          # one run uses one thread (threads: 1, hydra.job.env_set)
gpus_per_node: null       # null: no GPU asked for (CPU fits, trainer.accelerator=cpu, the tested setting)
mem_gb: 2                 # one run peaks at about 0.5 GB
nodes: 1                  # one node, one task: a run is one process; a second task would run the same job
tasks_per_node: 1         # into the same folder, which the first one holds (metriclearn/learning/run_directory.py)
array_parallelism: 48     # array tasks running at once: the paper's 48-run grid all at once
max_num_timeout: 0        # no requeue on timeout: a run cannot resume, and its folder then holds a killed run
                          # (stale lock), refused until rerun with overwrite=true
setup: null               # shell lines run before each task, e.g. ["module load python/3.11"]; the task runs the
                          # Python that started the sweep (sys.executable): keep the venv on a shared file system
additional_parameters: {} # other sbatch options, e.g. {mail-user: me@example.org, mail-type: END}
