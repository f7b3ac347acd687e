"""The shipped preference datasets, installed as the package ``metriclearn.datasets``.

Each folder is one dataset (format: README.md here). The folder stays at the top of the
repository; pyproject.toml maps it into the package, so the configs' ``paths.datasets`` finds it
through importlib.resources in editable and regular installs.
"""
