"""The package's one exception type."""

__all__ = ["MetricLearnError"]


class MetricLearnError(ValueError):
    """Raised for every failure a user can cause: a bad file, config key, shape or target.

    Messages quote the offending input and name the file, row, column or key and the
    expected form.
    """
