"""Read ``ros__parameters`` YAML files into one flat ``{name: value}`` mapping (ROS-free).

The offline runner merges the same file list that the nodes get with ``--params-file`` (see
docs/architecture.md, "Parameters and config files"); the base files and their order are listed
once, in ``config/layers.txt`` (:func:`base_config_files`). Every section (``/**``, a node name, a
namespaced node) is merged; nested dictionaries are flattened with ``.``
(``robot: {shell_mass: 0.3}`` -> ``robot.shell_mass``); later files override earlier ones.

:func:`check_parameter_files` is the check every start runs before anything else (the nodes'
``run_node``, the container, ``scripts/run_scenario.sh`` through ``python -m
pdsr_common.config_files FILE...``): one line naming the file (and the line of a YAML error),
a key that no component declares or a value its spec refuses (wrong type, out of range); an
empty file is a warning.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from pdsr_common.parameter_registry import check_known, registered_schemas
from pdsr_common.parameter_spec import ParameterSpec

PARAMETERS_KEY = "ros__parameters"
LAYERS_FILE = "layers.txt"
"""The file of the config directory that lists the base parameter files in layering order."""
EXIT_OK = 0
EXIT_BAD_FILE = 2
"""Exit code of ``python -m pdsr_common.config_files`` for a refused file."""


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}} -> {"a.b": 1}``."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def _sections(node: Any, path: Path, where: str) -> list[Mapping[str, Any]]:
    if not isinstance(node, Mapping):
        return []  # a value outside any ros__parameters section: reported by the caller
    if PARAMETERS_KEY in node:
        params = node[PARAMETERS_KEY]
        if params is None:
            return []
        if not isinstance(params, Mapping):
            raise ValueError(f"{path}: '{where}/{PARAMETERS_KEY}' is not a mapping")
        return [params]
    found: list[Mapping[str, Any]] = []
    for key, value in node.items():
        found += _sections(value, path, f"{where}/{key}".replace("//", "/"))
    return found


def load_parameter_file(path: str | Path) -> dict[str, Any]:
    """The flat parameters of one file. Raises ``FileNotFoundError``/``ValueError`` naming it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"parameter file '{path}' not found")
    try:
        document = _load_yaml(path.read_text())
    except UnicodeDecodeError:
        raise ValueError(f"{path}: malformed parameter file: not UTF-8 text") from None
    except yaml.YAMLError as error:
        raise ValueError(_yaml_error(path, error)) from None
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise ValueError(f"{path}: malformed parameter file: top level must be a mapping of "
                         f"node names (e.g. '/**') to '{PARAMETERS_KEY}'")
    sections = []
    for key, value in document.items():
        sections += _sections(value, path, str(key))
    if not sections and document:
        raise ValueError(f"{path}: no '{PARAMETERS_KEY}' section (expected '/**: "
                         f"{PARAMETERS_KEY}: ...')")
    flat: dict[str, Any] = {}
    for section in sections:
        flat.update(flatten(section))
    return flat


FAST_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""libyaml's parser with PyYAML's safe constructors (the same documents), where PyYAML was
built with it: a tenth of the pure-Python parser's time."""


def _load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, parsed by :data:`FAST_LOADER`; a document it refuses is parsed
    again by the pure-Python parser, whose error (its problem and line) is the one reported."""
    try:
        return yaml.load(text, Loader=FAST_LOADER)
    except yaml.YAMLError:
        return yaml.safe_load(text)


def _yaml_error(path: Path, error: yaml.YAMLError) -> str:
    """One line: ``FILE:LINE: not valid YAML: problem`` (line 1-based, where YAML says)."""
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    problem = getattr(error, "problem", None) or str(error)
    context = getattr(error, "context", None)
    where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
    reason = " ".join(f"{problem}{f' ({context})' if context else ''}".split())
    return f"{where}: not valid YAML: {reason}"


def _specs_by_name() -> dict[str, list[ParameterSpec]]:
    by_name: dict[str, list[ParameterSpec]] = {}
    for specs in registered_schemas().values():
        for spec in specs:
            by_name.setdefault(spec.name, []).append(spec)
    return by_name


def check_parameter_files(paths: Iterable[str | Path]) -> tuple[dict[str, Any], list[str]]:
    """Load and check ``paths`` as a start does: the merged parameters and the warnings
    (an empty file). Raises ``FileNotFoundError``/``ValueError`` (one line naming the file)
    for a missing file, a YAML error (with its line), a key no installed component declares,
    or a value that a component's spec refuses (e.g. a string for a number): each file is
    checked on its own, so a later file's bad value is never hidden by an earlier one's."""
    by_name = _specs_by_name()
    merged: dict[str, Any] = {}
    warnings = []
    for path in paths:
        flat = load_parameter_file(path)
        if not flat:
            warnings.append(f"{path}: empty parameter file (no parameters in it)")
        try:
            check_known(flat)
            for name, value in flat.items():
                for spec in by_name.get(name, ()):
                    spec.validate(value)
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None
        merged.update(flat)
    return merged, warnings


def load_parameter_files(paths: Iterable[str | Path]) -> dict[str, Any]:
    """Merge the flat parameters of ``paths`` in order (later files override earlier ones)."""
    merged: dict[str, Any] = {}
    for path in paths:
        merged.update(load_parameter_file(path))
    return merged


def base_config_files(config_dir: str | Path) -> list[Path]:
    """The base parameter files of a run, in layering order: the names listed in
    ``config_dir/layers.txt`` (one per line, ``#`` comments), the one place the list is written.

    Raises ``FileNotFoundError`` naming the list or a listed file that is missing.
    """
    config_dir = Path(config_dir)
    listing = config_dir / LAYERS_FILE
    if not listing.is_file():
        raise FileNotFoundError(f"layering list '{listing}' not found")
    files = []
    for line in listing.read_text().splitlines():
        name = line.split("#", 1)[0].strip()
        if not name:
            continue
        path = config_dir / name
        if not path.is_file():
            raise FileNotFoundError(f"parameter file '{path}' (listed in {listing}) not found")
        files.append(path)
    return files


def main(argv: Iterable[str] | None = None) -> int:
    """``python -m pdsr_common.config_files FILE...``: check the files (warnings and the error
    on stderr, one line each); exit 0 or :data:`EXIT_BAD_FILE`."""
    import sys

    paths = list(sys.argv[1:] if argv is None else argv)
    try:
        _merged, warnings = check_parameter_files(paths)
    except (ValueError, OSError) as error:
        print(f"parameter files: error: {error}", file=sys.stderr)
        return EXIT_BAD_FILE
    for warning in warnings:
        print(f"parameter files: warning: {warning}", file=sys.stderr)
    return EXIT_OK


if __name__ == "__main__":
    raise SystemExit(main())
