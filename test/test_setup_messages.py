"""scripts/setup.sh's step messages promise no time a fresh machine does not keep: measured, a
fresh venv's pip step took 96 s and a fresh colcon build 80-150 s on the project's 2-core VM
(issue 21; 149 s at load 6-7 for this branch's build), so no step may say "about N s" with N
under a minute."""

from __future__ import annotations

import re

from repo_paths import REPO_ROOT

SECONDS_CLAIM = re.compile(r"about (\d+) ?s\b")
SLOW_STEPS = ("installing pinned dependencies", "colcon build")


def step_messages() -> list[str]:
    text = (REPO_ROOT / "scripts" / "setup.sh").read_text()
    return re.findall(r'^\s*step "([^"]*)"', text, flags=re.MULTILINE)


def test_slow_steps_claim_no_seconds():
    messages = step_messages()
    for name in SLOW_STEPS:
        matching = [m for m in messages if m.startswith(name)]
        assert matching, f"setup.sh has no step '{name}'"
        for message in matching:
            claims = [int(n) for n in SECONDS_CLAIM.findall(message)]
            assert all(n >= 60 for n in claims), message
            assert "minute" in message, message  # what a fresh machine takes, in its unit
