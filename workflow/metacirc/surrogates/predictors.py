"""The forward-pass backend of a sampler's predictors: batched mean and standard
deviation of chosen outputs of a saved metamodel, through NumPy (the networks' weights in
:mod:`metacirc.surrogates.numpy_forward`) or one compiled TensorFlow call.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pandas as pd

from metacirc.surrogates.base import Surrogate
from metacirc.surrogates.numpy_forward import network_forward, supports_numpy_forward

#: ``x (n, d) -> (mean (n, k), std (n, k))``: the ``Predictor`` of
#: :mod:`metacirc.analysis.posterior`, which this layer does not import.
BatchPrediction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
#: Forward passes of the sampler's predictors: ``numpy`` (the networks' weights in
#: :mod:`metacirc.surrogates.numpy_forward`, float32 arithmetic as trained: no per-call
#: TensorFlow dispatch) or ``tensorflow`` (one compiled call).
PREDICTOR_BACKENDS = ("numpy", "tensorflow")


def _checked_backend(backend: str) -> None:
    if backend not in PREDICTOR_BACKENDS:
        raise ValueError(f"predictor backend {backend!r} is not one of {list(PREDICTOR_BACKENDS)}")


def network_predictor(surrogate: Surrogate, columns: Sequence[str],
                      backend: str = "numpy") -> BatchPrediction:
    """Batched prediction of ``columns`` with zero emulator standard deviation: a NumPy
    forward pass where the surrogate is a plain dense network (``backend="numpy"``), else
    its compiled TensorFlow forward map."""
    _checked_backend(backend)
    index = [surrogate.output_names.index(c) for c in columns]
    if backend == "numpy" and supports_numpy_forward(surrogate):
        forward_np = network_forward(surrogate, np.float32)

        def predict_numpy(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            mean = forward_np(x)[:, index]
            return mean, np.zeros_like(mean)

        return predict_numpy
    import tensorflow as tf  # here, not at the top: keeps TensorFlow out of import time

    forward = surrogate.tensorflow_forward()
    compiled = tf.function(lambda x: tf.gather(forward(x), index, axis=1),
                           reduce_retracing=True)

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean = compiled(tf.constant(x, tf.float32)).numpy().astype(float)
        return mean, np.zeros_like(mean)

    return predict


def ensemble_predictor(surrogate: Surrogate, columns: Sequence[str],
                       backend: str = "numpy") -> BatchPrediction:
    """Mean and calibrated predictive standard deviation of ``columns`` of a metamodel with
    its own spread (``has_std``, e.g. ``nn_ensemble``): its NumPy forward pass where it has
    one (:meth:`~metacirc.surrogates.base.Surrogate.numpy_predictor`, ``backend="numpy"``;
    an ensemble of dense networks: all members at once), else its compiled call
    (:meth:`~metacirc.surrogates.base.Surrogate.batched_predictor`), else through the
    surrogate's tables."""
    _checked_backend(backend)
    names = surrogate.input_names
    index = [surrogate.output_names.index(c) for c in columns]
    compiled = surrogate.numpy_predictor(np.float32) if backend == "numpy" else None
    if compiled is None:  # e.g. one TensorFlow call for all members
        compiled = surrogate.batched_predictor()
    if compiled is not None:

        def predict_compiled(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            mean, std = compiled(x)
            return mean[:, index], std[:, index]

        return predict_compiled

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        table = pd.DataFrame(x, columns=names)
        return (surrogate.predict(table)[list(columns)].to_numpy(float),
                surrogate.predict_std(table)[list(columns)].to_numpy(float))

    return predict
