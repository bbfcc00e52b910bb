"""Scenarios from the shipped presets and from TOML files (the reader is
:mod:`flexjoint.scenario_toml`; the data types are :mod:`flexjoint.scenario`)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from ._io import parse_toml, quote, read_text
from .errors import ParameterError, ScenarioError

if TYPE_CHECKING:
    from .scenario import Scenario

PRESET_PACKAGE = "flexjoint.scenarios"


def preset_names() -> list[str]:
    """Names of the scenario files shipped with the package."""
    files = resources.files(PRESET_PACKAGE).iterdir()
    return sorted(f.name.removesuffix(".toml") for f in files if f.name.endswith(".toml"))


def preset_description(name: str) -> str:
    """The ``description`` of preset ``name``, read without building the scenario."""
    text, source = read_scenario_text(name)
    description = parse_toml(text, source).get("description", "")
    return description if isinstance(description, str) else ""


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a preset by name (see :func:`preset_names`) or a TOML file by path.

    Either layout gives a :class:`~flexjoint.scenario.Scenario`: a file with
    ``[[links]]`` an n-link arm (``scenario.is_arm``, ``scenario.n`` joints), any
    other file a single link (n = 1). Both run with :func:`flexjoint.simulate`.

    Raises
    ------
    ScenarioError
        For an unknown preset, an unreadable file, invalid TOML, an unknown key,
        a wrong type or a value out of range; the message names the key.

    Examples
    --------
    >>> load_scenario("paper-position").name, load_scenario("two-link-position").n
    ('paper-position', 2)
    """
    data, source = _parsed(name_or_path)
    if "links" in data:
        from .arm_scenario_toml import arm_scenario_from_mapping

        return arm_scenario_from_mapping(data, source=source)
    from .scenario_toml import scenario_from_mapping  # the design layers, only when needed

    return scenario_from_mapping(data, source=source)


def load_link_scenario(name_or_path: str | Path, command: str) -> Scenario:
    """:func:`load_scenario` for code that serves one link only; ``command`` names it in
    the refusal of an arm file."""
    scenario = load_scenario(name_or_path)
    if scenario.is_arm:
        raise ScenarioError(f"{scenario.name}: {command} serves single-link scenarios only")
    return scenario


def _parsed(name_or_path: str | Path) -> tuple[dict[str, object], str]:
    text, source = read_scenario_text(name_or_path)
    try:
        return parse_toml(text, source), source
    except ScenarioError:
        raise
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None


def read_scenario_text(name_or_path: str | Path) -> tuple[str, str]:
    """The TOML text of a preset or file and a label of its source (for messages).

    A file must be a regular UTF-8 file of at most 1 MiB (:func:`flexjoint._io.read_text`).
    """
    if not isinstance(name_or_path, str | Path):
        raise ScenarioError(
            "a scenario is a preset name or a path to a TOML file, got "
            f"{type(name_or_path).__name__}"
        )
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        try:
            return read_text(path, "scenario file"), quote(str(path))
        except ParameterError as exc:
            raise ScenarioError(str(exc)) from None
    name = str(name_or_path)
    if name not in preset_names():
        raise ScenarioError(
            f"unknown scenario {quote(name)}: not a file and not a preset; "
            f"presets: {', '.join(preset_names())}"
        )
    resource = resources.files(PRESET_PACKAGE).joinpath(f"{name}.toml")
    return resource.read_text(encoding="utf-8"), f"preset {name}"
