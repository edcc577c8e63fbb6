"""docs/architecture.md's "may import" table holds for every package's code (AST, no ROS).

The table is the one source: each `pdsr_*` name written bare (not in backticks) in a package's
"may import" cell is a package it may import. Every import of a `pdsr_*` package in a non-test
module under src/PKG/PKG/, also one inside a function or under ``if TYPE_CHECKING:``, must be of
the package itself or of one its cell names.
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from repo_paths import REPO_ROOT

ARCHITECTURE = REPO_ROOT / "docs" / "architecture.md"
SOURCES = REPO_ROOT / "src"
PACKAGE_NAME = re.compile(r"\bpdsr_[a-z_]+\b")
CODE_SPAN = re.compile(r"`[^`]*`")
TABLE_HEADING = "## Packages"
PACKAGE_COLUMN = "package"
IMPORTS_COLUMN = "may import"


def _cells(row: str) -> list[str]:
    return [cell.strip() for cell in row.strip().strip("|").split("|")]


def allowed_imports(document: str) -> dict[str, set[str]]:
    """package -> the pdsr packages it may import (itself included), from the first table
    after the ``## Packages`` heading of ``document``."""
    lines = document[document.index(TABLE_HEADING):].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    header = _cells(lines[start])
    name_column, imports_column = header.index(PACKAGE_COLUMN), header.index(IMPORTS_COLUMN)
    table: dict[str, set[str]] = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = _cells(line)
        package = cells[name_column].strip("`")
        grants = CODE_SPAN.sub("", cells[imports_column])
        table[package] = set(PACKAGE_NAME.findall(grants)) | {package}
    return table


def pdsr_imports(source: str, filename: str) -> list[tuple[int, str]]:
    """(line, imported module) of every absolute import of a ``pdsr_*`` module in ``source``,
    wherever it stands (module level, function, class, conditional)."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        found += [(node.lineno, name) for name in names if name.startswith("pdsr_")]
    return sorted(found)


def source_packages() -> dict[str, Path]:
    """package name -> its directory, for every package under src/ (a package.xml)."""
    return {path.parent.name: path.parent for path in sorted(SOURCES.glob("*/package.xml"))}


def forbidden_imports(table: dict[str, set[str]], packages: dict[str, Path],
                      root: Path = REPO_ROOT) -> list[str]:
    """One line per import the table does not allow: ``file:line: imports X`` (the file
    relative to ``root``)."""
    lines = []
    for package, directory in packages.items():
        for path in sorted((directory / package).rglob("*.py")):
            for line, module in pdsr_imports(path.read_text(), str(path)):
                imported = module.split(".")[0]
                if imported not in table[package]:
                    lines.append(f"{path.relative_to(root)}:{line}: imports {module} "
                                 f"({package} may import: "
                                 f"{', '.join(sorted(table[package] - {package})) or 'none'})")
    return lines


def test_every_package_has_a_row_and_every_row_names_known_packages():
    table = allowed_imports(ARCHITECTURE.read_text())
    packages = source_packages()
    assert set(table) == set(packages)
    unknown = {package: names - set(packages) for package, names in table.items()
               if names - set(packages)}
    assert not unknown, unknown


def test_every_import_of_a_pdsr_package_is_allowed_by_the_table():
    table = allowed_imports(ARCHITECTURE.read_text())
    offenders = forbidden_imports(table, source_packages())
    assert not offenders, "imports docs/architecture.md does not allow:\n" + "\n".join(offenders)


def imported_packages(package: str, directory: Path) -> set[str]:
    """The other pdsr packages the non-test code of ``package`` imports."""
    found = {module.split(".")[0] for path in (directory / package).rglob("*.py")
             for _, module in pdsr_imports(path.read_text(), str(path))}
    return found - {package}


def declared_dependencies(directory: Path) -> set[str]:
    """The ``exec_depend``/``depend`` names of a package's package.xml (it must parse)."""
    root = ET.parse(directory / "package.xml").getroot()
    return {element.text.strip() for tag in ("exec_depend", "depend")
            for element in root.iter(tag) if element.text}


def test_every_imported_package_is_an_exec_dependency():
    # colcon orders the build and a binary install pulls in the packages by package.xml
    missing = {package: sorted(imported_packages(package, directory)
                               - declared_dependencies(directory))
               for package, directory in source_packages().items()}
    missing = {package: names for package, names in missing.items() if names}
    assert not missing, missing


def test_the_simulator_imports_neither_the_controller_nor_the_bags():
    # issue 23's target, stated on its own so that a table edit cannot silently relax it
    table = allowed_imports(ARCHITECTURE.read_text())
    assert not {"pdsr_control", "pdsr_bag", "pdsr_studies"} & table["pdsr_sim"]
    assert not {"pdsr_sim", "pdsr_studies"} & table["pdsr_control"]


def test_the_table_parser_reads_each_row_cell():
    document = ("# x\n\n## Packages\n\n| package | role | may import |\n| --- | --- | --- |\n"
                "| `pdsr_a` | a | - |\n"
                "| `pdsr_b` | uses pdsr_c | pdsr_a (only `pdsr_d.py`); numpy |\n"
                "\n| package | may import |\n| --- | --- |\n| `pdsr_z` | pdsr_a |\n")
    assert allowed_imports(document) == {"pdsr_a": {"pdsr_a"}, "pdsr_b": {"pdsr_a", "pdsr_b"}}


def test_the_import_finder_sees_imports_anywhere_and_skips_relative_ones():
    source = ("import os\nimport pdsr_a.b as ab, numpy\nfrom pdsr_c import d\n"
              "def f():\n    from pdsr_e.f import g\n"
              "if TYPE_CHECKING:\n    import pdsr_h\n"
              "from . import pdsr_local\nfrom .pdsr_x import y\n"
              "class K:\n    def m(self):\n        import pdsr_i\n")
    assert pdsr_imports(source, "<test>") == [(2, "pdsr_a.b"), (3, "pdsr_c"), (5, "pdsr_e.f"),
                                              (7, "pdsr_h"), (12, "pdsr_i")]


def test_a_forbidden_import_is_named_with_its_file_and_line(tmp_path):
    package = tmp_path / "pdsr_a"
    (package / "pdsr_a").mkdir(parents=True)
    (package / "pdsr_a" / "m.py").write_text("import pdsr_b\n\ndef f():\n    import pdsr_c.x\n")
    table = {"pdsr_a": {"pdsr_a", "pdsr_b"}}
    assert forbidden_imports(table, {"pdsr_a": package}, tmp_path) == [
        "pdsr_a/pdsr_a/m.py:4: imports pdsr_c.x (pdsr_a may import: pdsr_b)"]
