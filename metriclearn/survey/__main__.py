"""``python -m metriclearn.survey``: the same as ``metriclearn-survey``."""

from metriclearn.survey.command_line import main

if __name__ == "__main__":
    main()
