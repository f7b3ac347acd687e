"""The vendored jsPsych files of the survey (metriclearn/survey/static/jspsych/): fetched from the npm registry,
checked against their record.

`vendor` fetches each pinned package (`PACKAGES`) with ``npm pack NAME@VERSION`` into a temporary
folder (needs `npm`, only here: the survey's users need no Node), copies its minified browser
build (and jsPsych's stylesheet), and writes VERSIONS.json, which records per file the package,
its version, npm's integrity hash of the tarball and the file's SHA-256. The npm tarballs hold no
license file, so LICENSE.md (written too) states the MIT license their package.json files declare.
`check` compares the files with VERSIONS.json, without the network. ``scripts/vendor_jspsych.py``
is its command line.

>>> check()
[]
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import tarfile
import tempfile
from pathlib import Path

__all__ = ["JSPSYCH_FOLDER", "LICENSE", "PACKAGES", "VERSIONS", "check", "fetch", "vendor"]

#: Where the survey's pages load jsPsych from.
JSPSYCH_FOLDER = Path(__file__).resolve().parent / "static" / "jspsych"
VERSIONS = "VERSIONS.json"
#: package -> (version, {file in the tarball: vendored name})
PACKAGES = {
    "jspsych": ("8.3.0", {"package/dist/index.browser.min.js": "jspsych.js", "package/css/jspsych.css": "jspsych.css"}),
    "@jspsych/plugin-html-button-response": (
        "2.1.0",
        {"package/dist/index.browser.min.js": "plugin-html-button-response.js"},
    ),
    "@jspsych/plugin-instructions": ("2.1.0", {"package/dist/index.browser.min.js": "plugin-instructions.js"}),
}
LICENSE = """# Vendored third-party files

The files in this folder are unmodified builds from the npm registry (versions and hashes in
VERSIONS.json; `python scripts/vendor_jspsych.py` re-fetches them):

- `jspsych.js`, `jspsych.css`: jsPsych (https://www.jspsych.org), npm package `jspsych`;
- `plugin-html-button-response.js`, `plugin-instructions.js`: the npm packages
  `@jspsych/plugin-html-button-response` and `@jspsych/plugin-instructions`.

All three are by Josh de Leeuw and the jsPsych contributors and declare the MIT license in their
package.json (the tarballs ship no license file; the text below is the MIT license). `jspsych.js`
bundles seedrandom (David Bau, MIT) and `jspsych.css` embeds the Open Sans font from
@fontsource/open-sans (SIL Open Font License 1.1).

MIT License

Copyright (c) Josh de Leeuw and the jsPsych contributors

Permission is hereby granted, free of charge, to any person obtaining a copy of this software and
associated documentation files (the "Software"), to deal in the Software without restriction,
including without limitation the rights to use, copy, modify, merge, publish, distribute,
sublicense, and/or sell copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all copies or
substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING BUT
NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM, OUT
OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.
"""


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def fetch(target: Path) -> dict:
    """npm pack each pinned package and copy its files into `target`; returns the VERSIONS.json record."""
    record = {}
    with tempfile.TemporaryDirectory() as folder:
        for package, (version, files) in PACKAGES.items():
            result = subprocess.run(
                ["npm", "pack", "--json", f"{package}@{version}"],
                cwd=folder,
                capture_output=True,
                text=True,
                check=True,
            )
            [packed] = json.loads(result.stdout)
            with tarfile.open(Path(folder) / packed["filename"]) as tar:
                for member, name in files.items():
                    data = tar.extractfile(member).read()
                    (target / name).write_bytes(data)
                    record[name] = {
                        "package": package,
                        "version": version,
                        "integrity": packed["integrity"],
                        "source": member,
                        "sha256": sha256(data),
                    }
    return record


def check(target: Path = JSPSYCH_FOLDER) -> list[str]:
    """The vendored files whose bytes differ from VERSIONS.json (or are missing)."""
    record = json.loads((target / VERSIONS).read_text())
    return [
        name
        for name, entry in record.items()
        if not (target / name).is_file() or sha256((target / name).read_bytes()) != entry["sha256"]
    ]


def vendor(target: Path = JSPSYCH_FOLDER) -> dict:
    """`fetch` into `target` (created), then write its VERSIONS.json and LICENSE.md; returns the record."""
    target.mkdir(parents=True, exist_ok=True)
    record = fetch(target)
    (target / VERSIONS).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    (target / "LICENSE.md").write_text(LICENSE)
    return record
