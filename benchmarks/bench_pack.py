"""Engine throughput on the settled `pack` bed (same as `plugdem bench pack`).

    .venv/bin/python benchmarks/bench_pack.py [--particles 20000] [--steps 5000]
        [--repeats 3] [--threads 2] [--walls planes|mesh|both] [--bonded]
        [--bond-scale 1.0] [--scaling] [--json]

Prints particle-steps per second (median of the repeats and every run; the cases run
side by side in turns of 250 steps), contacts, listed pairs, bonds, neighbour-list
rebuilds, threads, memory per particle; with --walls both the cost of a 10k-triangle
mesh box relative to five planes, with --bonded the bonded / unbonded throughput (every
touching pair bonded), both as the median of the repeats' ratios.
"""

from plugdem.cli import app

if __name__ == "__main__":
    import sys

    app(["bench", "pack", *sys.argv[1:]])
