"""Peak resident memory and CPU time of fresh ``ibtree`` processes on the hostile corpus.

For every file of ``tests/data/fuzz/corpus/``: maps through ``ibtree solve FILE --beta 10
--max-cells 4194304`` (the fuzz budget; a zarr store's ``zarr.json`` replaced by the file, a
GeoTIFF with ``--chunk 1024``, read window by window), documents through ``ibtree.load`` /
``ibtree.load_path``, scenarios through ``ibtree.io.read_scenarios``, each in a new process.
Prints, per file, the exit status, the lines on stderr, the CPU seconds and the peak RSS
(``getrusage`` of the child) against the allowance of 100 MiB + 20 x the file's size, and a
summary; and the same for a process that only starts (``ibtree --version``), the floor every
refusal pays. An input ends well as a result (exit 0, nothing on stderr) or as one line and
exit 2 within the memory allowance, either way within 10 s of CPU time.

Usage: ``python benchmarks/hostile_rss.py``
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "data" / "fuzz" / "corpus"
SEEDS = ROOT / "tests" / "data" / "fuzz" / "seeds"
ALLOWANCE = 100 << 20

_LOAD = (
    "import sys, ibtree\ntry:\n    ibtree.{0}(sys.argv[1])\nexcept ibtree.InputError as e:\n"
    "    print('ibtree: error:', e, file=sys.stderr); sys.exit(2)\n"
)
_SCEN = (
    "import sys, ibtree\ntry:\n    ibtree.io.read_scenarios(sys.argv[1])\nexcept ibtree.InputError as e:\n"
    "    print('ibtree: error:', e, file=sys.stderr); sys.exit(2)\n"
)


#: CPU seconds an input may take (the fuzz harness's limit).
CPU_LIMIT = 10.0


def _run(command, cwd) -> tuple[int, str, int, float]:
    """Exit status, stderr, peak RSS (bytes) and CPU seconds of one child (``wait4`` gives its
    own rusage)."""
    with tempfile.TemporaryFile() as errors:
        process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.DEVNULL, stderr=errors)
        _, status, usage = os.wait4(process.pid, 0)
        process.returncode = os.waitstatus_to_exitcode(status)
        errors.seek(0)
        text = errors.read().decode("utf-8", "replace")
        return process.returncode, text, usage.ru_maxrss * 1024, usage.ru_utime + usage.ru_stime


def main() -> None:
    ibtree = [sys.executable, "-m", "ibtree"]
    _, _, floor, _ = _run(ibtree + ["--version"], ROOT)
    print(f"floor: ibtree --version peaks at {floor / 2**20:.1f} MiB")
    rows = []
    files = sorted(CORPUS.rglob("*"))
    for path in files:
        if not path.is_file():
            continue
        target = path.parent.name
        with tempfile.TemporaryDirectory() as folder:
            folder = Path(folder)
            if target == "ros_yaml":
                shutil.copy(SEEDS / "ros_yaml" / "map.pgm", folder / "map.pgm")
                name = "map.yaml"
            elif target == "zarr_metadata":
                shutil.copytree(SEEDS / "zarr_metadata" / "store", folder / "map.zarr")
                name = "map.zarr/zarr.json"
            else:
                name = path.name
            shutil.copy(path, folder / name)
            name = "map.zarr" if target == "zarr_metadata" else name
            if target in ("abstraction_json", "abstraction_npz"):
                command = [sys.executable, "-c", _LOAD.format("load"), name]
            elif target == "path_json":
                command = [sys.executable, "-c", _LOAD.format("load_path"), name]
            elif target == "movingai_scen":
                command = [sys.executable, "-c", _SCEN, name]
            else:
                command = ibtree + ["solve", name, "--beta", "10", "--max-cells", str(2**22)]
                command += ["--chunk", "1024"] if target == "geotiff" else []
            code, stderr, peak, cpu = _run(command, folder)
        size = path.stat().st_size
        lines = [line for line in stderr.splitlines() if line.strip()]
        refused = code == 2 and len(lines) == 1 and "Traceback" not in stderr and peak <= ALLOWANCE + 20 * size
        ok = (refused or (code == 0 and not lines)) and cpu <= CPU_LIMIT
        rows.append((ok, f"{target}/{path.name}", code, len(lines), peak, ALLOWANCE + 20 * size, cpu))
    for ok, name, code, count, peak, allowed, cpu in rows:
        print(
            f"{'ok  ' if ok else 'FAIL'} {name:<60} exit {code} lines {count} "
            f"peak {peak / 2**20:7.1f} MiB of {allowed / 2**20:7.1f} cpu {cpu:5.2f} s"
        )
    failed = sum(not ok for ok, *_ in rows)
    results = sum(row[2] == 0 for row in rows)
    print(
        f"{len(rows) - failed} of {len(rows)} ended well ({results} results, the others refused in one line within "
        f"100 MiB + 20 x their size), each within {CPU_LIMIT:g} s of CPU; largest peak "
        f"{max(r[4] for r in rows) / 2**20:.1f} MiB, most CPU {max(r[6] for r in rows):.2f} s"
    )
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
