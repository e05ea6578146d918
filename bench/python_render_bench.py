"""A render from Python against the same library render in C++, in one run.

    PYTHONPATH=build/python python3 bench/python_render_bench.py [bag size] [runs]

Both render the synthetic bag from the CLI's opening view under the baggage preset at 1280x720,
warm (the raycaster and transfer function kept). Python's uint8 frame adds one pass over the
pixels (premultiplied float RGBA to bytes), its float32 frame one copy. Target: within 5% of C++.
"""
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import voxlens


def timed(call, runs):
    call()  # untimed: the first render builds the raycaster's structures
    seconds = []
    for _ in range(runs):
        start = time.perf_counter()
        call()
        seconds.append(time.perf_counter() - start)
    return min(seconds) * 1e3, statistics.median(seconds) * 1e3


def main():
    size = int(sys.argv[1]) if len(sys.argv) > 1 else 256
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    build = pathlib.Path(voxlens.__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory() as folder:
        bag = pathlib.Path(folder) / "bag.vdb"
        voxlens.synth("baggage", size).save(bag)
        volume = voxlens.open(bag)
        rows = []
        for round_ in range(2):  # alternated, so that a noisy moment does not fall on one side only
            done = subprocess.run([build / "bench" / "voxlens_bench_render_call", bag, "1280", "720", str(runs)],
                                  capture_output=True, text=True, check=True)
            rows.append(("C++ Raycaster::render", *map(float, done.stdout.split())))
            rows.append(("Python render uint8", *timed(lambda: volume.render(size=(1280, 720)), runs)))
            rows.append(("Python render float32", *timed(lambda: volume.render(size=(1280, 720), dtype="float32"), runs)))
    print(f"bag {size}^3, 1280x720, step 0.5, {runs} warm runs per row, two alternated rounds ({os.cpu_count()} cores)")
    print(f"{'round':<6} {'call':<24} {'min ms':>9} {'median ms':>10} {'median / C++':>13}")
    for n, (name, low, median) in enumerate(rows):
        cpp = rows[n - n % 3][2]
        print(f"{n // 3 + 1:<6} {name:<24} {low:9.2f} {median:10.2f} {median / cpp:13.3f}")
    print("target: Python within 5% of C++ (median / C++ <= 1.05)")


if __name__ == "__main__":
    main()
