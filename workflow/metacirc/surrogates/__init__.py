"""Metamodels of the 0D models behind one interface (:class:`Surrogate`).

Each method lives in its own module and registers itself in :mod:`.registry`; callers
build one with :func:`build_surrogate` and read one back with :func:`load_surrogate`.
"""

from metacirc.surrogates.base import ExtrapolationWarning, Surrogate, SurrogateInputError
from metacirc.surrogates.files import SurrogateFileError
from metacirc.surrogates.registry import METHODS, build_surrogate, load_surrogate, method_names

__all__ = [
    "METHODS",
    "ExtrapolationWarning",
    "Surrogate",
    "SurrogateFileError",
    "SurrogateInputError",
    "build_surrogate",
    "load_surrogate",
    "method_names",
]
