"""Seeds of the study's stages, derived from the master seed.

The bottom floor of the package: imports nothing from metacirc, so that any layer (the
study's entry settings, the surrogates' ensembles) can derive a seed without importing
upward.
"""

from __future__ import annotations

import zlib

import numpy as np


def derive_seed(seed: int, *labels: str) -> int:
    """A 32-bit seed for one stage, derived from the master seed and stage labels.

    Stages get independent streams, and changing one label changes only that stream.
    """
    keys = [zlib.crc32(label.encode()) for label in labels]
    return int(np.random.SeedSequence([seed, *keys]).generate_state(1)[0])
