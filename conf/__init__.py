"""metriclearn's Hydra configs, installed as the package ``metriclearn.conf`` (``pkg://metriclearn.conf``).

The folder stays at the top of the repository; pyproject.toml maps it into the package, so
``metriclearn-train`` finds it through importlib.resources in editable and regular installs.
"""
