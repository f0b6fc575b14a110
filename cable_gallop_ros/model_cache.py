"""Models built from a stay's cable file, cached on disk.

A stay may name its cable description (``stays.<name>.cable_file``) instead of a model
file: the model is then built when the node (or a replay) starts, about half a second
for the shipped stay, and kept in the cache folder for the next start. The cache key is
the SHA-256 of the cable file's bytes, every aerodynamic data file's bytes and the
software version, so editing either file or upgrading the package builds afresh.

Cache folder: ``$XDG_CACHE_HOME/cable_gallop_ros/models`` (``~/.cache/...`` when
XDG_CACHE_HOME is unset), one ``<cable>-<key>.model.json`` per input. A damaged
cache file is rebuilt; a folder that cannot be written is no error (the model is used
from memory and the reason is returned for the log).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

from . import __version__
from .config import load_cable
from .files import safe_file_stem
from .model_file import ModelFileError, PrecomputedModel, load_model, save_model
from .precompute import build_model
from .yaml_fields import ConfigError

CACHE_SUBFOLDER = Path("cable_gallop_ros") / "models"


def cache_folder() -> Path:
    """Where built models are kept (see the module docstring)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / CACHE_SUBFOLDER


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {path}: {exc.strerror or exc}") from None


@dataclass(frozen=True)
class CachedModel:
    """A model built from a cable file.

    Attributes:
        model: the model.
        path: its cache file (None when it could not be written).
        note: what happened, for the log ("built ...", "from the cache ...").
    """

    model: PrecomputedModel
    path: Path | None
    note: str


def model_for_cable(cable_path: str | Path) -> CachedModel:
    """The model of the cable description at ``cable_path``: cached, or built and cached.

    Raises:
        ConfigError: the cable or its aerodynamic data file is unreadable or invalid.
    """
    cable_path = Path(cable_path)
    # Validates both files and names the aero files; the drag check, which needs scipy,
    # waits for a build (a cached model's files passed it when it was built).
    config = load_cable(cable_path, check_drag=False)
    digest = hashlib.sha256()
    parts = [_read_bytes(cable_path), *(_read_bytes(Path(p)) for p in config.aero_paths),
             __version__.encode()]
    for part in parts:
        digest.update(hashlib.sha256(part).digest())  # hash of hashes: no ambiguous joins
    # The cable's name is free text from the file: made safe, it names no other folder.
    path = cache_folder() / f"{safe_file_stem(config.name)}-{digest.hexdigest()[:16]}.model.json"
    if path.is_file():
        try:
            return CachedModel(load_model(path), path, f"model from the cache {path}")
        except ModelFileError:
            pass  # damaged or from an incompatible format: rebuilt below
    model = build_model(load_cable(cable_path))
    try:
        save_model(model, path)
    except ModelFileError as exc:
        return CachedModel(model, None, f"model built from {cable_path}, not cached: {exc}")
    return CachedModel(model, path, f"model built from {cable_path}, cached at {path}")
