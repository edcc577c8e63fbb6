"""Read ``ros__parameters`` YAML files into one flat ``{name: value}`` mapping (ROS-free).

The offline runner merges the same file list that the nodes get with ``--params-file`` (see
docs/architecture.md, "Parameters and config files"); the base files and their order are listed
once, in ``config/layers.txt`` (:func:`base_config_files`). Every section (``/**``, a node name, a
namespaced node) is merged; nested dictionaries are flattened with ``.``
(``robot: {shell_mass: 0.3}`` -> ``robot.shell_mass``); later files override earlier ones.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

PARAMETERS_KEY = "ros__parameters"
LAYERS_FILE = "layers.txt"
"""The file of the config directory that lists the base parameter files in layering order."""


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
        document = yaml.safe_load(path.read_text())
    except UnicodeDecodeError:
        raise ValueError(f"{path}: malformed parameter file: not UTF-8 text") from None
    except yaml.YAMLError as error:
        reason = str(error).replace("\n", " ")
        raise ValueError(f"{path}: not valid YAML: {reason}") from None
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
