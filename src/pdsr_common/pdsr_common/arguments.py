"""argparse ``type=`` converters shared by the project's command-line tools."""

from __future__ import annotations

import argparse


def non_negative_int(text: str) -> int:
    """An integer >= 0; ``argparse.ArgumentTypeError`` (one line naming the text) otherwise."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value
