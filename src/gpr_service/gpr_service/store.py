"""A model's dataset and fitted state on disk: one file per model, written atomically.

``<data_dir>/<model>.gpr.npz`` is a NumPy ``.npz`` archive (no pickles): the arrays of
:meth:`GprModel.to_state` plus ``meta``, a JSON document with ``format`` = ``cell_gpr_model`` and
``format_version``. It is written to a temporary file in the same directory, flushed to disk and
renamed over the old one, so a crash at any moment leaves either the old or the new file, never
a torn one. Loading refuses, with a :class:`ModelFileError` naming the file, anything that is not
such a file (corrupt, truncated, foreign, another model's, a newer format).
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .model import GprError, GprModel

FORMAT = 'cell_gpr_model'
FORMAT_VERSION = 1
SUFFIX = '.gpr.npz'


class ModelFileError(RuntimeError):
    """A model file that cannot be used; the message names the file and the reason."""


def model_path(data_dir: Path, name: str) -> Path:
    return Path(data_dir) / f'{name}{SUFFIX}'


def save(model: GprModel, data_dir: Path) -> Path:
    """Write the model's file atomically; return its path."""
    data_dir = Path(data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    meta, arrays = model.to_state()
    meta = {'format': FORMAT, 'format_version': FORMAT_VERSION, **meta}
    path = model_path(data_dir, model.name)
    descriptor, temporary = tempfile.mkstemp(prefix=f'.{model.name}.', suffix='.tmp', dir=data_dir)
    try:
        with os.fdopen(descriptor, 'wb') as stream:
            np.savez(stream, meta=np.array(json.dumps(meta)), **arrays)  # type: ignore[arg-type]
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    directory = os.open(data_dir, os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    return path


def load(path: Path, expected_name: str | None = None) -> GprModel:
    """The model kept in ``path``; ModelFileError if it is not a usable model file."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: archive[key] for key in archive.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as error:
        raise ModelFileError(f'{path}: not a readable model file ({error})') from error
    if 'meta' not in arrays:
        raise ModelFileError(f'{path}: not a model file of this project (no "meta" entry)')
    try:
        meta = json.loads(str(arrays.pop('meta')))
    except ValueError as error:
        raise ModelFileError(f'{path}: its "meta" entry is not JSON ({error})') from error
    if not isinstance(meta, dict) or meta.get('format') != FORMAT:
        found = meta.get('format') if isinstance(meta, dict) else meta
        raise ModelFileError(f'{path}: not a {FORMAT} file (format {found!r})')
    if meta.get('format_version') != FORMAT_VERSION:
        raise ModelFileError(f'{path}: format version {meta.get("format_version")!r}, this code reads {FORMAT_VERSION}')
    if expected_name is not None and meta.get('name') != expected_name:
        raise ModelFileError(f'{path}: holds model {meta.get("name")!r}, not {expected_name!r}')
    try:
        return GprModel.from_state(meta, arrays)
    except (KeyError, TypeError, ValueError, GprError, AssertionError) as error:
        raise ModelFileError(f'{path}: inconsistent model file ({type(error).__name__}: {error})') from error


def set_aside(path: Path, stamp: str) -> Path:
    """Rename an unusable file out of the way (kept for a post-mortem, never deleted)."""
    target = path.with_name(f'{path.name}.unusable-{stamp}')
    os.replace(path, target)
    return target
