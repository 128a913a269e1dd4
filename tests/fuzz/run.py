"""``make fuzz``: every target for N inputs (default 100,000), one process per target, then a
table of inputs, results, refusals, distinct errors and crashes.

With Atheris installed (the ``fuzz`` extra) each target runs under libFuzzer, coverage-guided
over the ibtree modules, with a mutator that mixes libFuzzer's byte mutations with those of
:mod:`mutate` (headers, truncation, numbers at the limits); otherwise the inputs come from
:mod:`mutate` alone. Each process limits its address space to its size at start plus
``--headroom`` MiB, so an allocation past the cell budget (2**22 cells) fails as a
MemoryError, counted as a crash. Inputs that failed are saved under ``--out``.

Usage: ``python tests/fuzz/run.py [--inputs N] [--targets a,b] [--out DIR] [--engine atheris|mutate]``
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _limit_memory(headroom_mib: int) -> None:
    with open("/proc/self/status") as handle:
        size = next(int(line.split()[1]) * 1024 for line in handle if line.startswith("VmSize:"))
    limit = size + (headroom_mib << 20)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


class _Recorder:
    """The tally of one target, written to ``stats`` as JSON every few hundred inputs."""

    def __init__(self, name: str, out: Path, total: int) -> None:
        from harness import Tally

        self.tally = Tally(name)
        self.out = out
        self.total = total
        self.started = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)

    def add(self, outcome, data: bytes, path: str) -> None:
        failures = self.tally.crashes
        self.tally.add(outcome, data, path)
        if self.tally.crashes > failures:
            digest = hashlib.sha1(data).hexdigest()[:16]
            (self.out / f"crash-{digest}").write_bytes(data)
            (self.out / f"crash-{digest}.txt").write_text(outcome.detail + "\n")
        if self.tally.inputs % 250 == 0 or self.tally.inputs >= self.total:
            self.write()

    def write(self) -> None:
        tally = self.tally
        stats = {
            "target": tally.name,
            "inputs": tally.inputs,
            "results": tally.results,
            "refused": sum(tally.errors.values()),
            "distinct": len(tally.errors),
            "crashes": tally.crashes,
            "failures": dict(tally.failures),
            "max_seconds": tally.max_seconds,
            "max_grown": tally.max_grown,
            "seconds": time.perf_counter() - self.started,
        }
        temporary = self.out / "stats.json.part"
        temporary.write_text(json.dumps(stats, indent=1))
        os.replace(temporary, self.out / "stats.json")


def child(name: str, inputs: int, out: Path, engine: str, seed: int, headroom: int) -> None:
    """Fuzz one target in this process (the parent starts one per target)."""
    if engine == "atheris":
        import atheris

        with atheris.instrument_imports(include=["ibtree"]):
            import ibtree  # noqa: F401
    import harness
    from mutate import Mutator
    from targets import TARGETS, prepare

    warnings.simplefilter("error")  # as under pytest: a warning printed is a failure too
    target = TARGETS[name]
    work = Path(tempfile.mkdtemp(prefix=f"ibtree-fuzz-{name}-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None))
    path = str(prepare(target, work))
    recorder = _Recorder(name, out, inputs)
    seeds = target.seeds()
    _limit_memory(headroom)

    def one(data: bytes) -> None:
        outcome = harness.run_input(target.call, data, path)
        if outcome.detail.startswith("hang"):
            # The first input to reach a compiled kernel pays Numba's compilation (seconds of
            # CPU on an empty cache), once a process: a hang is an input that is slow again.
            outcome = harness.run_input(target.call, data, path)
        recorder.add(outcome, data, path)
        if recorder.tally.inputs >= inputs:
            recorder.write()
            os._exit(0)

    if engine == "mutate":
        for data in seeds:
            one(data)
        for data in Mutator(seeds, seed):
            one(data)
        return
    import atheris

    mutator = Mutator(seeds, seed)

    def mutate(data: bytes, max_size: int, mutation_seed: int) -> bytes:
        mutator.random.seed(mutation_seed)
        if mutation_seed % 2:
            return atheris.Mutate(data, max_size)
        mutator.seeds = [data] if data else seeds
        return next(mutator)[:max_size]

    corpus = work / "corpus"
    corpus.mkdir()
    for index, data in enumerate(seeds):
        (corpus / f"seed-{index}").write_bytes(data)
    argv = [
        sys.argv[0],
        str(corpus),
        f"-seed={seed}",
        "-timeout=10",
        "-max_len=65536",
        "-rss_limit_mb=0",
        f"-runs={inputs + len(seeds) + 10}",
        "-print_final_stats=0",
        "-close_fd_mask=3",
    ]
    atheris.Setup(argv, one, custom_mutator=mutate)
    atheris.Fuzz()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=100_000)
    parser.add_argument("--targets", default="")
    parser.add_argument("--out", default="fuzz-out")
    parser.add_argument("--engine", choices=("atheris", "mutate", "auto"), default="auto")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--headroom", type=int, default=1536, help="MiB of address space past the start")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    out = Path(args.out)
    engine = args.engine
    if engine == "auto":
        try:
            import atheris  # noqa: F401

            engine = "atheris"
        except ImportError:
            engine = "mutate"
    if args.child:
        child(args.child, args.inputs, out / args.child, engine, args.seed, args.headroom)
        return 0
    from harness import Tally
    from targets import TARGETS

    names = [n for n in args.targets.split(",") if n] or list(TARGETS)
    print(f"engine {engine}, {args.inputs} inputs per target, cell budget 2**22, output in {out}", flush=True)
    print(Tally.header().replace("max MiB", "max MiB*") + f" {'status':>8}", flush=True)
    total_crashes = 0
    for name in names:
        command = [
            sys.executable,
            str(Path(__file__).resolve()),
            "--child",
            name,
            "--inputs",
            str(args.inputs),
            "--out",
            str(out),
            "--engine",
            engine,
            "--seed",
            str(args.seed),
            "--headroom",
            str(args.headroom),
        ]
        started = time.perf_counter()
        finished = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        stats_path = out / name / "stats.json"
        stats = (
            json.loads(stats_path.read_text())
            if stats_path.exists()
            else {
                "inputs": 0,
                "results": 0,
                "refused": 0,
                "distinct": 0,
                "crashes": 0,
                "max_seconds": 0.0,
                "max_grown": 0,
            }
        )
        status = "ok" if finished.returncode == 0 else f"exit {finished.returncode}"
        crashes = stats["crashes"] + (0 if finished.returncode == 0 else 1)
        if finished.returncode != 0:
            (out / name).mkdir(parents=True, exist_ok=True)
            (out / name / "stderr.txt").write_bytes(finished.stderr[-20000:])
        total_crashes += crashes
        print(
            f"{name:<22} {stats['inputs']:>9} {stats['results']:>8} {stats['refused']:>8} {stats['distinct']:>9} "
            f"{crashes:>8} {stats['max_seconds']:>8.2f} {stats['max_grown'] / 2**20:>9.1f} {status:>8}"
            f"  ({time.perf_counter() - started:.0f} s)",
            flush=True,
        )
    print("* peak resident growth over the process's size before the input, refused inputs only")
    return 1 if total_crashes else 0


if __name__ == "__main__":
    sys.exit(main())
