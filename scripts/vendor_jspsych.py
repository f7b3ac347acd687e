"""Fetch jsPsych from the npm registry and vendor its built browser files into metriclearn/survey/static/jspsych/.

    python scripts/vendor_jspsych.py            # the pinned versions (metriclearn.survey.jspsych_files.PACKAGES)
    python scripts/vendor_jspsych.py --check    # only verify the vendored files against VERSIONS.json (no network)

Needs `npm` (only here: the survey's users need no Node); what is fetched and recorded:
`metriclearn.survey.jspsych_files`. --check exits with code 1 when a file differs.
"""

from __future__ import annotations

import argparse
import sys

from metriclearn.survey.jspsych_files import JSPSYCH_FOLDER, check, vendor


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="verify the vendored files, fetch nothing")
    args = parser.parse_args(argv)
    if args.check:
        bad = check(JSPSYCH_FOLDER)
        print("vendored jsPsych files match VERSIONS.json" if not bad else f"differ from VERSIONS.json: {bad}")
        return 1 if bad else 0
    record = vendor(JSPSYCH_FOLDER)
    print(f"vendored {len(record)} files into {JSPSYCH_FOLDER}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
