# SPDX-License-Identifier: BSD-3-Clause
"""Seeded mutation fuzzing of every reader, each input run in a guarded worker process.

    python fuzz/run.py --seconds 120                 # every target, 120 s each
    python fuzz/run.py --targets bt,dmap --seed 3    # some targets, another seed
    python fuzz/run.py --targets cast_rays --seconds 1e9 --inputs 10000   # a count, not a time

A worker process imports the package once and reads input after input, under an address-space
limit (RLIMIT_AS, --memory-mb above what the worker holds after its imports); the parent gives
each input --timeout seconds. An input's outcome is "ok" (it loaded), "clean" (ValueError,
FileNotFoundError or TypeError naming the file), "unclean" (any other exception, or one that does
not name the file), "memory" (MemoryError or std::bad_alloc under the limit), "hang" (the worker
did not answer in time; it is killed and restarted) or "crash" (the worker died, e.g. SIGSEGV).
Every input that is not ok or clean is kept in fuzz/regressions/<target>/, which
tests/python/test_fuzz_corpus.py replays. The table printed at the end counts the outcomes.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from mutate import mutate  # noqa: E402
from targets import CORPUS, REGRESSIONS, TARGETS  # noqa: E402

KEEP_PER_SIGNATURE = 3  #: inputs kept per kind of failure and run
KEEP_PER_TARGET = 40
RESTART_EVERY = 2000  #: a fresh worker after this many inputs


# ------------------------------------------------------------------------------------ worker side
def _vm_bytes() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) * 1024
    return 0


def worker(memory_mb: int, folder: Path) -> None:
    """Answer one JSON line per request line: {"target", "data"} -> {"outcome", "error"}."""
    import resource
    import traceback

    import targets

    protocol = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # the C++ libraries' own prints go nowhere
    import dronument.io.carmen  # noqa: F401  (imports before the limit is set)
    import dronument.localization  # noqa: F401
    import dronument.map  # noqa: F401
    import dronument.map.prepare  # noqa: F401
    import laspy  # noqa: F401
    import pye57  # noqa: F401
    import rosbags.highlevel  # noqa: F401
    import rosbags.rosbag2  # noqa: F401

    limit = _vm_bytes() + memory_mb * (1 << 20)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    protocol.write(json.dumps({"ready": True}) + "\n")
    for line in sys.stdin:
        request = json.loads(line)
        case = folder / "case"
        shutil.rmtree(case, ignore_errors=True)
        case.mkdir(parents=True)
        data = Path(request["data"]).read_bytes()
        path = targets.input_path(request["target"], data, case)
        outcome, error = "ok", ""
        try:
            targets.TARGETS[request["target"]].read(path)
        except BaseException as exc:  # every outcome is recorded, none escapes
            outcome = targets.verdict(exc, str(path), request["target"])
            error = f"{type(exc).__name__}: {str(exc)[:300]}"
            if outcome == "unclean":
                error += " @ " + " < ".join(
                    f"{Path(f.filename).name}:{f.lineno}"
                    for f in reversed(traceback.extract_tb(exc.__traceback__)[-3:])
                )
        protocol.write(json.dumps({"outcome": outcome, "error": error}) + "\n")


# ------------------------------------------------------------------------------------ parent side
class Guard:
    """A worker process and the protocol to it; restarted after a hang or a crash."""

    def __init__(self, memory_mb: int, timeout_s: float, folder: Path):
        self.memory_mb, self.timeout_s, self.folder = memory_mb, timeout_s, folder
        self.process: subprocess.Popen | None = None
        self.served = 0

    def _start(self) -> None:
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        self.process = subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--worker",
                "--memory-mb",
                str(self.memory_mb),
                "--folder",
                str(self.folder),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            env=env,
            text=True,
            bufsize=1,
        )
        reply = self._reply(120.0)
        if reply is None or not reply.get("ready"):
            raise RuntimeError("the fuzz worker did not start; run it by hand to see why")
        self.served = 0

    def _reply(self, timeout_s: float) -> dict | None:
        assert self.process is not None and self.process.stdout is not None
        ready, _, _ = select.select([self.process.stdout], [], [], timeout_s)
        if not ready:
            return None
        line = self.process.stdout.readline()
        return json.loads(line) if line else {}

    def stop(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            self.process = None

    def run(self, target: str, data_file: Path) -> tuple[str, str]:
        if self.process is None or self.served >= RESTART_EVERY:
            self.stop()
            self._start()
        assert self.process is not None and self.process.stdin is not None
        self.served += 1
        self.process.stdin.write(json.dumps({"target": target, "data": str(data_file)}) + "\n")
        self.process.stdin.flush()
        reply = self._reply(self.timeout_s)
        if reply is None:
            self.stop()
            return "hang", f"no answer in {self.timeout_s:g} s"
        if not reply:
            code = self.process.wait()
            self.process = None
            name = signal.Signals(-code).name if code < 0 else f"exit {code}"
            return "crash", f"worker died: {name}"
        return reply["outcome"], reply["error"]


def _seeds(target: str) -> list[bytes]:
    files = sorted(p for p in (CORPUS / target).glob("*") if p.is_file())
    files += sorted(p for p in (REGRESSIONS / target).glob("*") if p.is_file())
    return [p.read_bytes() for p in files]


def _signature(outcome: str, error: str) -> str:
    return outcome + ":" + re.sub(r"[0-9]+|'[^']*'", "#", error.split(" @ ")[-1][:120])


def fuzz_target(
    target: str,
    guard: Guard,
    seconds: float,
    seed: int,
    save: bool,
    work: Path,
    max_inputs: int = 0,
):
    seeds = _seeds(target)
    if not seeds:
        raise SystemExit(f"no seeds for {target} in {CORPUS / target}: run fuzz/make_corpus.py")
    rng = random.Random(f"{seed}-{target}")
    counts: Counter[str] = Counter()
    examples: Counter[str] = Counter()
    kept: Counter[str] = Counter()
    data_file = work / "data.bin"
    end = time.monotonic() + seconds
    first = list(seeds)  # the seeds themselves first
    while first or (time.monotonic() < end and (not max_inputs or counts["inputs"] < max_inputs)):
        data = first.pop(0) if first else mutate(rng.choice(seeds), TARGETS[target].kind, rng)
        data_file.write_bytes(data)
        outcome, error = guard.run(target, data_file)
        counts["inputs"] += 1
        counts[outcome] += 1
        if outcome in ("ok", "clean"):
            continue
        examples[error.split(":")[0] if outcome == "unclean" else outcome] += 1
        signature = _signature(outcome, error)
        if save and kept[signature] < KEEP_PER_SIGNATURE and sum(kept.values()) < KEEP_PER_TARGET:
            kept[signature] += 1
            folder = REGRESSIONS / target
            folder.mkdir(parents=True, exist_ok=True)
            name = f"{outcome}-{hashlib.sha1(data).hexdigest()[:12]}{TARGETS[target].suffix}"
            (folder / name).write_bytes(data)
            print(f"  {target}: {outcome}: {error[:200]} -> {name}", file=sys.stderr)
    return counts, examples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="time per target")
    parser.add_argument("--targets", default=",".join(TARGETS), help="comma-separated names")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--inputs", type=int, default=0, help="stop a target after this many inputs (0: no limit)"
    )
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per input")
    parser.add_argument("--memory-mb", type=int, default=2048, help="address space per input")
    parser.add_argument("--no-save", action="store_true", help="keep no failing inputs")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--folder", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.memory_mb, args.folder)
        return
    names = [t for t in args.targets.split(",") if t]
    unknown = sorted(set(names) - set(TARGETS))
    if unknown:
        raise SystemExit(f"unknown target(s) {unknown}; targets: {', '.join(TARGETS)}")
    rows = []
    with tempfile.TemporaryDirectory(prefix="dronument-fuzz-") as scratch:
        guard = Guard(args.memory_mb, args.timeout, Path(scratch))
        try:
            for name in names:
                counts, examples = fuzz_target(
                    name,
                    guard,
                    args.seconds,
                    args.seed,
                    not args.no_save,
                    Path(scratch),
                    args.inputs,
                )
                rows.append((name, counts, examples))
                print(f"{name}: {dict(counts)}", file=sys.stderr)
        finally:
            guard.stop()
    print(
        f"\nseed {args.seed}, {args.seconds:g} s per target, timeout {args.timeout:g} s, "
        f"{args.memory_mb} MB address space per input\n"
    )
    print(
        "| target | inputs | loaded | clean errors | crash | hang | memory blow-up | unclean | "
        "unclean examples |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    for name, c, examples in rows:
        shown = ", ".join(
            f"{k} ({n})" for k, n in examples.most_common(3) if k not in ("crash", "hang", "memory")
        )
        print(
            f"| {name} | {c['inputs']} | {c['ok']} | {c['clean']} | {c['crash']} | {c['hang']} "
            f"| {c['memory']} | {c['unclean']} | {shown} |"
        )
    if any(c["crash"] or c["hang"] or c["memory"] or c["unclean"] for _, c, _ in rows):
        sys.exit(1)


if __name__ == "__main__":
    main()
