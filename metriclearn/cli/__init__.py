"""The Hydra entry points and their checks: `metriclearn-train` (`metriclearn.cli.train`) and `metriclearn-evaluate`.

Each composes `conf/` (shipped as `metriclearn.conf`), checks the overrides
(`metriclearn.cli.config_overrides`) and the run's values (`metriclearn.cli.run_config`) before
any work, claims its run folder and writes metrics.json there. Hydra lives here and nowhere
lower in the package.
"""
