"""What every Khalasi command line shares: one-line usage errors with exit code 2.

A user mistake on a command line gets one line naming the argument and what
it allows (``prog: error: argument --seed: must be an integer in 0..2147483646,
got '-1'``), exit code 2, and nothing started or written: parse and check
everything before doing anything.  No rclpy import here (the CLIs that run no
ROS use it too).
"""
from __future__ import annotations

import argparse
import math


class UsageError(ValueError):
    """A bad command-line value; the message names the argument and what it allows."""


class CliParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line (no usage block) and exit 2."""

    def error(self, message: str):  # argparse's hook
        self.exit(2, f"{self.prog}: error: {message}\n")

    def fail(self, error: Exception | str):
        """Report a :class:`UsageError` (or any message) found after parsing, the same way."""
        self.error(str(error))


def int_in(lo: int, hi: int | None = None):
    """argparse ``type=`` for an integer in ``lo..hi`` (``hi`` None: no upper limit)."""
    allowed = f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}") from None
        if v < lo or (hi is not None and v > hi):
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}")
        return v

    parse.__name__ = "int"   # argparse names the type in some messages
    return parse


def float_in(lo: float, hi: float = math.inf, *, open_lo: bool = False):
    """argparse ``type=`` for a finite float in ``[lo, hi]`` (``(lo, hi]`` with ``open_lo``)."""
    allowed = ("a finite number" if lo == -math.inf else f"a number {'>' if open_lo else '>='} {lo:g}") + (
        "" if hi == math.inf else f" and <= {hi:g}")

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}") from None
        if not math.isfinite(v) or v < lo or v > hi or (open_lo and v == lo):
            raise argparse.ArgumentTypeError(f"must be {allowed}, got {text!r}")
        return v

    parse.__name__ = "float"
    return parse


__all__ = ["CliParser", "UsageError", "float_in", "int_in"]
