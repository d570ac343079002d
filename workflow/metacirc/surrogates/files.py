"""Writing and reading a surrogate's files: the same fit gives the same bytes, and a file
that cannot be read back is an error naming it.

``.npz`` and ``.keras`` files are zip archives whose members carry the time they were
written; here they carry a fixed date instead, and the Keras archive loses its save date
and the Python object ids of its config, so that two identical fits save identical files.
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

#: a fixed date for the members of the zip archives a surrogate writes (.npz, .keras)
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class SurrogateFileError(OSError):
    """A saved surrogate's file cannot be read back (damaged, truncated, of another kind)."""


@contextmanager
def reading(path: Path) -> Iterator[None]:
    """Turn any error raised while reading ``path`` into a :class:`SurrogateFileError`
    that names the file."""
    try:
        yield
    except SurrogateFileError:
        raise
    except Exception as error:  # whatever the library raises, name the file
        raise SurrogateFileError(
            f"{path}: cannot read this saved surrogate file ({type(error).__name__}: {error}); "
            f"it is damaged or incomplete: delete {path.parent} and fit it again"
        ) from error


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    """``np.savez`` with fixed member dates, so that equal arrays give equal bytes."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as archive:
        for name, array in arrays.items():
            member = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE)
            member.external_attr = 0o644 << 16
            with archive.open(member, "w", force_zip64=True) as handle:
                np.lib.format.write_array(handle, np.asanyarray(array), allow_pickle=False)


def normalise_keras_archive(path: Path) -> None:
    """Rewrite the Keras archive ``path`` (``.keras``) so that it depends on the network
    alone: no save date in ``metadata.json``, the ``shared_object_id`` values of
    ``config.json`` (Python object ids) renumbered in order of appearance, fixed member
    dates. Keras loads the result as it loads the original."""
    with zipfile.ZipFile(path) as archive:
        members = [(info.filename, archive.read(info.filename)) for info in archive.infolist()]
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as archive:
        for name, data in members:
            if name == "metadata.json":
                metadata = json.loads(data)
                metadata.pop("date_saved", None)
                data = json.dumps(metadata, sort_keys=True).encode()
            elif name == "config.json":
                data = json.dumps(_renumbered(json.loads(data), {})).encode()
            member = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            member.external_attr = 0o644 << 16
            archive.writestr(member, data)


def _renumbered(value: Any, ids: dict[Any, int]) -> Any:
    """``value`` with every ``shared_object_id`` replaced by its rank of appearance."""
    if isinstance(value, dict):
        result = {}
        for key, item in value.items():
            if key == "shared_object_id":
                result[key] = ids.setdefault(item, len(ids) + 1)
            else:
                result[key] = _renumbered(item, ids)
        return result
    if isinstance(value, list):
        return [_renumbered(item, ids) for item in value]
    return value
