"""The repository documents itself: references to docs/model-notes.md point at existing
anchors, and no document names a path of a development machine."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from repo_paths import REPO_ROOT

NOTES = REPO_ROOT / "docs" / "model-notes.md"
REFERENCE = re.compile(r"model-notes\.md#([a-z0-9-]+)")
MACHINE_PATH = re.compile(r"/work/|/home/\w+|/root/|shared/design")


def tracked_text_files() -> list:
    names = subprocess.run(["git", "ls-files"], cwd=REPO_ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    suffixes = (".py", ".md", ".yaml", ".sh", ".txt", ".toml", ".cfg", ".xml")
    return [REPO_ROOT / name for name in names if name.endswith(suffixes)]


def test_every_model_notes_reference_names_an_anchor_of_the_notes():
    anchors = set(re.findall(r'<a id="([a-z0-9-]+)"></a>', NOTES.read_text()))
    assert {"conventions", "f-sign", "rotating-plane", "sampled-loop"} <= anchors
    missing = []
    for path in tracked_text_files():
        for anchor in REFERENCE.findall(path.read_text(errors="replace")):
            if anchor not in anchors:
                missing.append((path.relative_to(REPO_ROOT), anchor))
    assert not missing, missing


def test_no_numbered_model_notes_items_and_no_machine_paths():
    offenders = []
    for path in tracked_text_files():
        if path.name == "test_docs_references.py":
            continue
        text = path.read_text(errors="replace")
        if "model-notes item" in text or MACHINE_PATH.search(text):
            offenders.append(path.relative_to(REPO_ROOT))
    assert not offenders, offenders


def test_the_departures_of_paper_reproduction_are_the_errata_of_the_notes_in_order():
    summary = (REPO_ROOT / "docs" / "paper-reproduction.md").read_text()
    section = summary.split("## Where this project departs from the paper", 1)[1].split("\n## ")[0]
    summary_anchors = re.findall(r"^\d\. \*\*.*?\]\(model-notes\.md#([a-z0-9-]+)\)", section,
                                 flags=re.MULTILINE)
    notes = NOTES.read_text()
    errata = notes.split('<a id="errata"></a>', 1)[1].split('<a id="limits"></a>')[0]
    notes_anchors = re.findall(r'<a id="([a-z0-9-]+)"></a>\n### \d\.', errata)
    assert summary_anchors == notes_anchors and len(notes_anchors) == 7


def test_architecture_core_interfaces_name_what_their_modules_define():
    """Every class or function the "Core interfaces" block of docs/architecture.md calls exists
    in the module its ``# module`` comment names (the block once put make_controller in
    controller_base); names assigned in the block (``sim = ...``) are variables."""
    import importlib

    text = (REPO_ROOT / "docs" / "architecture.md").read_text()
    block = text.split("## Core interfaces", 1)[1].split("```python\n", 1)[1].split("```")[0]
    module, checked, missing = None, 0, []
    assigned = set(re.findall(r"^(\w+) = ", block, flags=re.MULTILINE))
    for line in block.splitlines():
        header = re.match(r"# (pdsr_\w+\.\w+)", line)
        if header:
            module = importlib.import_module(header.group(1))
            continue
        code = line.split("#", 1)[0]
        for name in re.findall(r"(?<![.\w])([A-Za-z_]\w*)\(", code):
            if name in assigned:
                continue
            checked += 1
            if module is None or not hasattr(module, name):
                missing.append((module.__name__ if module else None, name))
    assert checked >= 6 and not missing, missing


def test_every_image_link_of_the_docs_names_a_committed_figure():
    """README.md and docs/*.md show figures by relative links; each must be a tracked PNG, and
    every figure set of docs/figures/<scenario>/ is shown complete in paper-reproduction.md."""
    tracked = set(subprocess.run(["git", "ls-files", "docs/figures"], cwd=REPO_ROOT,
                                 capture_output=True, text=True, check=True).stdout.split())
    image = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")
    broken, shown = [], set()
    for document in [REPO_ROOT / "README.md", *sorted((REPO_ROOT / "docs").glob("*.md"))]:
        for link in image.findall(document.read_text()):
            target = (document.parent / link).resolve().relative_to(REPO_ROOT).as_posix()
            shown.add(target)
            if target not in tracked:
                broken.append((document.name, link))
    assert not broken, broken
    figures = ("output", "tracking_error", "control_input", "control_zoom", "disturbance",
               "position")
    sets = {Path(name).parent.name for name in tracked if Path(name).parent.name != "figures"}
    sets.discard("ablation")  # scripts/ablation.py's own figures, not a scenario run
    assert "variable_slope" in sets
    for scenario in sorted(sets):
        for figure in figures:
            path = f"docs/figures/{scenario}/{figure}.png"
            assert path in tracked and path in shown, path
