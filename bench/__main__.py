"""`python -m bench`: every benchmark, one figure a line."""

import sys

from bench import batch_bench, firmware_bench, host_bench, identify_bench, plant_bench, replay_bench


def main() -> None:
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
