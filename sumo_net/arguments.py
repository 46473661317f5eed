"""Number types of the command line's options: each refuses a bad value in one line naming the option.

``add_argument("--workers", type=positive_int)`` makes argparse print
``massgrade batch: error: argument --workers: 0 is not an integer >= 1``
and exit 2 (:class:`OneLineParser`), before any work starts.  Every command
line of the project (sumo_net, analysis, runner) uses these types.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable

#: Largest seed: SUMO's ``--seed`` is a 32-bit signed integer.
MAX_SEED = 2**31 - 1


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (``prog: error: message``) and exit code 2."""

    def error(self, message: str):
        """Print ``<prog>: error: <message> (see <prog> --help)`` to stderr and exit 2."""
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def _integer(low: int, high: int | None) -> Callable[[str], int]:
    bounds = f">= {low}" if high is None else f"in [{low}, {high}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer {bounds}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text} is not an integer {bounds}")
        return value

    parse.__name__ = f"integer {bounds}"
    return parse


def _number(positive: bool) -> Callable[[str], float]:
    bounds = "> 0" if positive else ">= 0"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number {bounds}") from None
        if not math.isfinite(value) or value < 0 or (positive and value == 0):
            raise argparse.ArgumentTypeError(f"{text} is not a finite number {bounds}")
        return value

    parse.__name__ = f"number {bounds}"
    return parse


#: An integer >= 1 (workers, trucks, resamples).
positive_int = _integer(1, None)
#: A seed: an integer in [0, MAX_SEED].
seed = _integer(0, MAX_SEED)
#: A finite number > 0 (lengths, windows, gaps), and one >= 0 (durations that may be zero).
positive_float = _number(positive=True)
non_negative_float = _number(positive=False)
