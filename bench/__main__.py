"""`python -m bench`: every benchmark, one figure a line; the machine and the
yardstick (the seed's own servo.c control() in a C loop, measured in this
run) first, so that a figure can be read as a ratio on any machine."""

import os
import platform
import sys

from bench import batch_bench, firmware_bench, host_bench, identify_bench, plant_bench, replay_bench


def cpu_name() -> str:
    """The CPU's model name (Linux /proc/cpuinfo), else the platform's word."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    sys.stdout.write(f"machine: {cpu_name()}, {os.cpu_count()} cores, Python {platform.python_version()}\n")
    sys.stdout.write(
        f"yardstick: the seed's servo.c control(), ACD, C loop: {firmware_bench.seed_loop_ns():.1f} ns/tick\n"
    )
    sections = [
        ("firmware", firmware_bench.run),
        ("plant", plant_bench.run),
        ("host", host_bench.run),
        ("batch", batch_bench.run),
        ("identify", identify_bench.run),
        ("replay", replay_bench.run),
    ]
    for title, run in sections:
        sys.stdout.write(f"[{title}]\n")
        for name, value in run().items():
            sys.stdout.write(f"  {name:66s} {value:10.3f}\n")


if __name__ == "__main__":
    main()
