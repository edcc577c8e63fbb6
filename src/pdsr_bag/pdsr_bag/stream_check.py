"""Did the bag get every sample the plant published? The recording part of the health gate.

ROS-free. A realtime plant numbers its states ``seq = 0, 1, ...`` and writes how many it
published to its run summary (``states_published``, :mod:`pdsr_driver.run_summary`). A
recorder that cannot keep up loses samples without failing: the plant's reliable writer keeps
only its history depth (``pdsr_common.qos.STREAM_DEPTH``) of unacknowledged samples, and a
recorder starved for longer than that never gets the older ones (docs/reliability.md,
"Recorder losses"). ``scripts/run_scenario.sh`` therefore runs

    python3 -m pdsr_bag.stream_check BAG --summary SUMMARY.json [--topic /plant_state]
                                     [--metrics metrics.json]

which counts the distinct seqs of the topic in the bag, names the missing ones (gaps inside,
a missing head or tail against the published count), adds the result to metrics.json (key
``recording``) and exits :data:`EXIT_DEGRADED` (3) when any sample is missing, or when the
recorder's middleware reported samples of another topic lost (the bag's
``pdsr_bag.lost_by_topic``); 1 for a bag or summary it cannot read (one line).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import Any

DEFAULT_TOPIC = "/plant_state"
PUBLISHED_KEY = "states_published"
"""Key of the plant's published count in its run summary (pdsr_driver.run_summary)."""
METRICS_KEY = "recording"
"""Key of the result in metrics.json."""
SHOWN_GAPS = 5
"""Missing ranges named in the line (the rest are counted)."""
EXIT_OK = 0
EXIT_ERROR = 1
EXIT_DEGRADED = 3
"""As the timing gate's: completed (bag, metrics and figures written), degraded."""


@dataclass(frozen=True)
class StreamLosses:
    """What a numbered stream lost: ``expected`` samples (seq 0 .. expected - 1; None when
    not known: then only the gaps between the first and the last recorded seq count),
    ``recorded`` distinct seqs, ``missing`` ranges ``(first, last)`` inclusive."""

    topic: str
    expected: int | None
    recorded: int
    missing: tuple[tuple[int, int], ...] = field(default=())
    unexpected: int = 0
    """Recorded seqs outside 0 .. expected - 1 (a stream that is not the plant's)."""

    @property
    def lost(self) -> int:
        return sum(last - first + 1 for first, last in self.missing)

    def line(self) -> str:
        """One line naming the topic, the number lost and the first missing ranges."""
        of = f" of {self.expected}" if self.expected is not None else ""
        if not self.lost:
            text = f"{self.topic}: {self.recorded}{of} samples recorded, none lost"
        else:
            ranges = ", ".join(f"{a}" if a == b else f"{a}-{b}"
                               for a, b in self.missing[:SHOWN_GAPS])
            more = (f" and {len(self.missing) - SHOWN_GAPS} more ranges"
                    if len(self.missing) > SHOWN_GAPS else "")
            text = (f"{self.topic}: {self.lost}{of} samples lost in the bag "
                    f"({self.recorded} recorded; missing seq {ranges}{more})")
        if self.unexpected:
            text += f"; {self.unexpected} seqs outside 0..{self.expected - 1}"
        return text


def stream_losses(seqs: Iterable[int], expected: int | None, topic: str = DEFAULT_TOPIC
                  ) -> StreamLosses:
    """The missing seqs of a stream numbered from 0 (duplicates count once)."""
    distinct = sorted(set(int(seq) for seq in seqs))
    unexpected = 0
    if expected is not None:
        inside = [seq for seq in distinct if 0 <= seq < expected]
        unexpected = len(distinct) - len(inside)
        distinct = inside
    missing: list[tuple[int, int]] = []
    if expected is not None:
        previous = -1
        for seq in distinct:
            if seq > previous + 1:
                missing.append((previous + 1, seq - 1))
            previous = seq
        if expected > previous + 1:
            missing.append((previous + 1, expected - 1))
    else:
        for before, after in pairwise(distinct):
            if after > before + 1:
                missing.append((before + 1, after - 1))
    return StreamLosses(topic, expected, len(distinct), tuple(missing), unexpected)


def recorded_seqs(bag: str | Path, topic: str) -> tuple[list[int], dict[str, str]]:
    """The ``seq`` of every message of ``topic`` in ``bag`` and the bag's custom data;
    ``BagError`` for a bag that cannot be read."""
    from pdsr_bag.bag_io import BagReader

    reader = BagReader(bag)
    seqs = [int(item.message.seq) for item in reader.messages([topic])]
    return seqs, reader.custom_data


def published_count(summary_path: str | Path) -> int:
    """The plant's published count from its run summary; ValueError (one line) if absent."""
    try:
        data = json.loads(Path(summary_path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"realtime summary {summary_path}: {error}") from None
    value = data.get(PUBLISHED_KEY) if isinstance(data, dict) else None
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"realtime summary {summary_path}: no '{PUBLISHED_KEY}' count")
    return value


def recorder_lost(custom_data: dict[str, str]) -> dict[str, int]:
    """topic -> samples the recorder's middleware reported lost (its message-lost events,
    ``pdsr_bag.lost_by_topic`` of the bag's custom data), the topics with any; {} if absent
    or unreadable."""
    try:
        counts = json.loads(custom_data.get("pdsr_bag.lost_by_topic", "{}"))
    except ValueError:
        return {}
    if not isinstance(counts, dict):
        return {}
    return {str(topic): count for topic, count in sorted(counts.items())
            if isinstance(count, int) and not isinstance(count, bool) and count > 0}


def other_losses(lost_by_topic: dict[str, int], checked: str) -> list[str]:
    """One phrase per topic other than ``checked`` whose samples the recorder lost."""
    return [f"{topic}: the recorder lost {count} samples" for topic, count in
            lost_by_topic.items() if topic != checked]


def losses_mapping(losses: StreamLosses, lost_by_topic: dict[str, int]) -> dict[str, Any]:
    """The JSON of metrics.json's ``recording`` entry."""
    others = other_losses(lost_by_topic, losses.topic)
    return {"topic": losses.topic, "published": losses.expected, "recorded": losses.recorded,
            "lost": losses.lost, "missing": [list(pair) for pair in losses.missing],
            "unexpected_seqs": losses.unexpected, "recorder_lost_by_topic": lost_by_topic,
            "degraded": bool(losses.lost or others)}


def main(argv: Sequence[str] | None = None) -> int:
    """The check's command line (module docstring); returns the exit code."""
    parser = argparse.ArgumentParser(prog="python3 -m pdsr_bag.stream_check",
                                     description="count the samples a bag lost")
    parser.add_argument("bag", help="the recorded bag")
    parser.add_argument("--summary", help="the plant's run summary (its published count)")
    parser.add_argument("--published", type=int, default=None,
                        help="the published count, instead of --summary")
    parser.add_argument("--topic", default=DEFAULT_TOPIC, help="numbered topic (field seq)")
    parser.add_argument("--metrics", help=f"metrics.json to add the result to ({METRICS_KEY})")
    options = parser.parse_args(argv)
    from pdsr_bag.bag_io import BagError

    try:
        expected = (options.published if options.published is not None else
                    published_count(options.summary) if options.summary else None)
        seqs, custom = recorded_seqs(options.bag, options.topic)
    except (ValueError, BagError) as error:
        print(f"stream_check: {error}", file=sys.stderr)
        return EXIT_ERROR
    losses = stream_losses(seqs, expected, options.topic)
    lost_by_topic = recorder_lost(custom)
    if options.metrics:
        path = Path(options.metrics)
        metrics = json.loads(path.read_text()) if path.exists() else {}
        metrics[METRICS_KEY] = losses_mapping(losses, lost_by_topic)
        path.write_text(json.dumps(metrics, indent=2) + "\n")
    others = other_losses(lost_by_topic, options.topic)
    reasons = ([losses.line()] if losses.lost else []) + others
    print(f"[run] recording: {'; '.join([losses.line(), *others])}")
    if reasons:
        print(f"[run] completed, degraded: {'; '.join(reasons)}", file=sys.stderr)
        return EXIT_DEGRADED
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
