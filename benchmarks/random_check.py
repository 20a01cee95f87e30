"""The screen's random check alone: the 3D runs of ``--check-random K --seed S`` without
the uncertain stage (session 10's seed-3 check).

    python benchmarks/random_check.py STORE --check-random 40 --seed 3 \
        [--screen-version screen-6] [--shell-mesh 16] [--workers 2]

Makes the draw ``shellgrip sweep run --store STORE --resume --screen --shell-mesh 16
--check-random K --seed S`` would make on STORE, whose screen rows may be of an older
screen version (``--screen-version``: the ``CASE_VERSIONS`` entry their keys were made
with, so they are found instead of recomputed), and runs only the drawn designs in 3D
(records the draw in the store's ``screen_check`` meta entry like the sweep).  Re-apply
the current rules afterwards with ``benchmarks/rescreen.py STORE --write COPY``.
"""

from __future__ import annotations

import argparse
import sys


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("--check-random", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--screen-version", default=None,
                    help="CASE_VERSIONS['axisym'] of the stored screen rows")
    ap.add_argument("--shell-mesh", default="16")
    ap.add_argument("--workers", default="2")
    a = ap.parse_args()

    import shellgrip.sweep.definition as definition
    import shellgrip.sweep.screen as screen

    if a.screen_version:
        definition.CASE_VERSIONS["axisym"] = a.screen_version
    draw = screen.screen_check_cases

    def drawn_only(defn, rows, check_random=0, seed=0):
        return [], draw(defn, rows, check_random, seed)[1]

    screen.screen_check_cases = drawn_only  # the CLI looks it up at call time
    from shellgrip.cli import main as cli

    sys.argv = ["shellgrip", "sweep", "run", "--store", a.store, "--resume", "--screen",
                "--shell-mesh", a.shell_mesh, "--check-random", str(a.check_random),
                "--seed", str(a.seed), "--workers", a.workers, "--json", "--no-progress"]
    cli()


if __name__ == "__main__":
    main()
