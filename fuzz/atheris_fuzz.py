# SPDX-License-Identifier: BSD-3-Clause
"""Coverage-guided fuzzing of one reader with atheris (libFuzzer for Python), when installed:

    pip install atheris
    python fuzz/atheris_fuzz.py bt fuzz/corpus/bt -max_total_time=600 -rss_limit_mb=4096

The first argument names the target (see fuzz/targets.py); the rest go to libFuzzer (corpus
folders, -max_total_time, -timeout, -rss_limit_mb). Clean errors (ValueError, FileNotFoundError,
TypeError naming the file) are expected; anything else stops the run as a finding, which
libFuzzer writes as crash-<hash>: copy it into fuzz/regressions/<target>/ with the target's
suffix so that tests/python/test_fuzz_corpus.py replays it.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main() -> None:
    try:
        import atheris
    except ImportError:
        raise SystemExit("atheris is not installed: pip install atheris") from None
    if len(sys.argv) < 2 or sys.argv[1].startswith("-"):
        raise SystemExit(__doc__)
    target = sys.argv.pop(1)
    with atheris.instrument_imports(include=["dronument"]):
        import targets

        for module in ("dronument.io", "dronument.map", "dronument.io.carmen"):
            __import__(module)
    if target not in targets.TARGETS:
        raise SystemExit(f"unknown target {target!r}; targets: {', '.join(targets.TARGETS)}")
    folder = Path(tempfile.mkdtemp(prefix=f"dronument-atheris-{target}-"))

    def one_input(data: bytes) -> None:
        path = targets.input_path(target, data, folder)
        try:
            targets.TARGETS[target].read(path)
        except targets.CLEAN as error:
            if targets.verdict(error, str(path), target) != "clean":
                raise

    atheris.Setup(sys.argv, one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
