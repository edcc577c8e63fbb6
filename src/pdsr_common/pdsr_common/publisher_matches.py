"""One log line per change of a publisher's matched subscribers, as its DDS writer sees them.

A writer sends a volatile sample only to the readers it has matched, and a reader that has
matched the writer may not yet be matched by it. So whether a recorder will get a node's first
samples shows on the publishing side. ``scripts/run_scenario.sh`` starts the plant only after
the controller's and the scheduler's writers have logged a match (docs/architecture.md,
"Start-up order").
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks


def match_line(topic: str, current_count: int, change: int) -> str:
    """The log line of a change of ``change`` matched subscribers, ``current_count`` after it
    (empty for no change)."""
    if change == 0:
        return ""
    count = abs(change)
    verb = "matched" if change > 0 else "lost"
    return (f"publisher {topic} {verb} {count} subscriber{'' if count == 1 else 's'} "
            f"({current_count} now)")


def match_logging(logger, topic: str) -> PublisherEventCallbacks:
    """Event callbacks for ``create_publisher(..., event_callbacks=...)`` that log
    :func:`match_line` at info for the publisher of ``topic`` (its resolved name)."""

    def on_matched(status) -> None:
        line = match_line(topic, int(status.current_count), int(status.current_count_change))
        if line:
            logger.info(line)

    return PublisherEventCallbacks(matched=on_matched)
