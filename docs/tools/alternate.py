#!/usr/bin/env python3
"""Times whole commands, run alternately, and prints each one's median, tenth percentile and fastest (ms).

    python3 docs/tools/alternate.py N "CMD A" "CMD B" ...

Each of the N rounds runs every command once, in the order given, so that a machine whose speed drifts from minute
to minute (this one does, by up to 1.7 times) slows them alike. README's Speed section compares commits so:
`simulate` of the commit before against this one's, each with its own --out folder.
"""
import statistics
import subprocess
import sys
import time


def main() -> int:
    if len(sys.argv) < 3 or not sys.argv[1].isdigit() or int(sys.argv[1]) < 1:
        print(__doc__, file=sys.stderr)
        return 2
    rounds, commands = int(sys.argv[1]), [c.split() for c in sys.argv[2:]]
    times = [[] for _ in commands]
    for _ in range(rounds):
        for t, c in zip(times, commands):
            start = time.perf_counter()
            r = subprocess.run(c, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            if r.returncode != 0:
                print(f"{' '.join(c)}: exit status {r.returncode}", file=sys.stderr)
                return 1
            t.append((time.perf_counter() - start) * 1e3)
    for t, c in zip(times, commands):
        s = sorted(t)
        print(f"median {statistics.median(s):7.2f} ms  p10 {s[len(s) // 10]:7.2f}  fastest {s[0]:7.2f}  {' '.join(c)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
