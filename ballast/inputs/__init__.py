"""Readers of scene inputs: the scene TOML file, the BallastDEM 1.0 parameter and structure
files, and STL/OBJ meshes.

Every reader validates what it reads and raises `ballast.InputError` naming the file, the
1-based line and the field of the first problem, with what was expected.
"""
from .blocks import read_blocks, write_blocks
from .legacy import (LEGACY_KEYS, UNUSED_KEYS, LegacyParameters, read_legacy_parameters,
                     read_legacy_parameters_string, scene_from_legacy)
from .meshfile import read_mesh_file
from .scene_toml import read_scene_toml, read_scene_toml_string
from .structure import read_structure, read_structure_string
from .toml_locator import TomlLocator

__all__ = ["read_scene_toml", "read_scene_toml_string", "read_legacy_parameters",
           "read_legacy_parameters_string", "scene_from_legacy", "LegacyParameters",
           "LEGACY_KEYS", "UNUSED_KEYS", "read_structure", "read_structure_string",
           "read_mesh_file", "TomlLocator", "read_blocks", "write_blocks"]
