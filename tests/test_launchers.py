"""Sweeps through Hydra's launchers: the cluster config (SLURM) composes without a cluster."""

from __future__ import annotations

from hydra import compose, initialize_config_module

from metriclearn.train import CONFIG_PACKAGE


def _hydra_config(*overrides: str):
    with initialize_config_module(config_module=CONFIG_PACKAGE, version_base="1.3"):
        return compose("config", overrides=list(overrides), return_hydra_config=True).hydra


def test_the_cluster_launcher_is_the_plugins_slurm_launcher_with_the_keys_a_cluster_user_sets():
    hydra = _hydra_config("hydra/launcher=cluster")
    launcher = hydra.launcher
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert {k: launcher[k] for k in ("partition", "account", "timeout_min", "cpus_per_task", "gpus_per_node", "mem_gb",
                                     "nodes", "tasks_per_node", "array_parallelism", "max_num_timeout", "setup")} == {
        "partition": None, "account": None, "timeout_min": 10, "cpus_per_task": 1, "gpus_per_node": 0, "mem_gb": 2,
        "nodes": 1, "tasks_per_node": 1, "array_parallelism": 48, "max_num_timeout": 0, "setup": None}
    assert launcher.submitit_folder == f"{hydra.sweep.dir}/.submitit/%j"  # a key it does not set keeps the plugin's value
    # (a key of cluster.yaml that the plugin's schema lacks, a misspelling, fails the composition); each takes an override
    launcher = _hydra_config("hydra/launcher=cluster", "hydra.launcher.partition=gpu", "hydra.launcher.gpus_per_node=1",
                             "hydra.launcher.setup=[module load python/3.11]").launcher
    assert (launcher.partition, launcher.gpus_per_node, list(launcher.setup)) == ("gpu", 1, ["module load python/3.11"])
    assert _hydra_config("hydra/launcher=submitit_local").launcher._target_.endswith(".LocalLauncher")
