"""Deep ensemble of the default network: ``members`` dense NN surrogates (method ``nn``),
each from its own seed, giving a mean and a calibrated standard deviation.

Fit: a seeded share ``calibration_fraction`` of the training rows is held out; every
member is the ``nn`` surrogate with the ensemble's network settings, fitted on the other
rows from the seed ``derive_seed(seed, "member", k)`` (its own weights, batch order and
early-stopping split). The prediction is the members' mean; the raw spread is their
standard deviation (``ddof = 1``). On the held-out rows the spread is calibrated by
split-conformal scores (:mod:`metacirc.surrogates.calibration`): :meth:`predict_std`
gives the calibrated standard deviation (the one-sigma half-width) and
:meth:`predict_interval` the calibrated central interval of any level.

Members are fitted on one TensorFlow thread each, so the fit does not depend on
``threads``: with ``threads = 1`` one after another in this process, with more in up to
``threads`` worker processes side by side (TensorFlow's seeds and thread pools are per
process, so members cannot share one process concurrently and stay reproducible).

Saved state: ``members/<k>/`` (each a saved ``nn`` surrogate, with its own fit time) and
``calibration.npz``; the spec's ``info`` holds no time, so identical fits save identical files.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from metacirc.io import atomic_path
from metacirc.surrogates.base import Surrogate, SurrogateInputError
from metacirc.surrogates.calibration import SpreadCalibration

MEMBER_METHOD = "nn"
MEMBERS_FOLDER = "members"
CALIBRATION_FILE = "calibration.npz"
#: settings of the ensemble itself; every other setting is the members' (method nn)
ENSEMBLE_SETTINGS = ("members", "calibration_fraction", "sizes")


def member_seed(seed: int, k: int) -> int:
    """The seed of member ``k`` of an ensemble of seed ``seed``."""
    from metacirc.config import derive_seed

    return derive_seed(seed, "member", str(k))


def calibration_rows(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded, sorted indices of the fitting and calibration rows of ``n`` training rows:
    ``round(fraction·n)`` held out, at least one, and at least two left to fit."""
    from metacirc.config import derive_seed

    if n < 3:
        raise SurrogateInputError(
            f"nn_ensemble: {n} training rows; at least 3 are needed (2 to fit, 1 to calibrate)"
        )
    order = np.random.default_rng(derive_seed(seed, "calibration")).permutation(n)
    n_calibration = min(n - 2, max(1, round(fraction * n)))
    return np.sort(order[n_calibration:]), np.sort(order[:n_calibration])


def fit_member_job(job_file: str | Path) -> Path:
    """Fit the member described by the pickled job ``job_file`` on one TensorFlow thread
    and save it in the job's ``directory`` (what a worker process runs)."""
    from metacirc.surrogates.registry import build_surrogate

    with open(job_file, "rb") as handle:
        job = pickle.load(handle)  # written by EnsembleSurrogate._fit_in_processes
    member = build_surrogate(MEMBER_METHOD, job["inputs"], job["outputs"], job["settings"],
                             seed=job["seed"], threads=1)  # fmt: skip
    member.fit(job["x"], job["y"])
    member.save(job["directory"])
    return Path(job["directory"])


def _run_worker(job_file: Path) -> None:
    """One worker process: ``python -m metacirc.surrogates.ensemble <job file>`` (a fresh
    interpreter, so that it neither inherits TensorFlow's state nor re-runs the caller's
    main script, as a multiprocessing child would under Snakemake's script runner)."""
    package_root = str(Path(__file__).resolve().parents[2])
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": package_root + (os.pathsep + path if path else "")}
    result = subprocess.run([sys.executable, "-m", __name__, str(job_file)], env=env,
                            capture_output=True, text=True, check=False)  # fmt: skip
    if result.returncode != 0:
        raise RuntimeError(
            f"nn_ensemble: the worker fitting {job_file.stem} failed "
            f"(exit {result.returncode}):\n{result.stderr[-3000:]}"
        )


class EnsembleSurrogate(Surrogate):
    """Mean and calibrated spread of ``members`` independently seeded ``nn`` networks.

    Settings: ``members`` (at least 2), ``calibration_fraction`` (share of the training
    rows held out to calibrate the spread), ``sizes`` (``largest``: the sweep fits the
    full training size only; ``all``: every size) and the ``nn`` settings of the members.
    """

    method: ClassVar[str] = "nn_ensemble"
    has_std: ClassVar[bool] = True

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.members: list[Surrogate] = []
        self.calibration: SpreadCalibration | None = None

    # ------------------------------------------------------------------ public
    def member_settings(self) -> dict[str, Any]:
        """The settings each member gets (method ``nn``)."""
        return {k: v for k, v in self.settings.items() if k not in ENSEMBLE_SETTINGS}

    def predict_members(self, X: pd.DataFrame) -> list[pd.DataFrame]:
        """Every member's prediction (physical units), tables with the index of ``X``."""
        x = self._ready_input(X)
        return [pd.DataFrame(m, columns=self.output_names, index=X.index)
                for m in self._member_predictions(x)]  # fmt: skip

    def predict_std(self, X: pd.DataFrame, calibrated: bool = True) -> pd.DataFrame:
        """Predictive standard deviation of every output (physical units): calibrated on
        the held-out rows (the half-width of the calibrated 68.27 % interval), or, with
        ``calibrated=False``, the members' raw standard deviation."""
        x = self._ready_input(X)
        std = self._raw_std(self._member_predictions(x))
        if calibrated:
            std = self._ready_calibration().calibrated_std(std)
        return pd.DataFrame(std, columns=self.output_names, index=X.index)

    def predict_interval(
        self, X: pd.DataFrame, level: float, calibrated: bool = True
    ) -> tuple[pd.DataFrame, pd.DataFrame]:
        """Lower and upper ends of the central interval of ``level`` (e.g. 0.9): conformal
        (``calibrated``) or Gaussian on the raw spread (``mean ± z·std``)."""
        from metacirc.surrogates.calibration import gaussian_half_width

        x = self._ready_input(X)
        members = self._member_predictions(x)
        mean, std = members.mean(axis=0), self._raw_std(members)
        if calibrated:
            half = self._ready_calibration().half_width(std, level)
        else:
            half = gaussian_half_width(level) * std
        frame = lambda a: pd.DataFrame(a, columns=self.output_names, index=X.index)  # noqa: E731
        return frame(mean - half), frame(mean + half)

    # ------------------------------------------------------------------ Surrogate
    def _fit(self, x: np.ndarray, y: np.ndarray) -> None:
        count, fraction = self._checked_settings()
        fit_rows, calibration = calibration_rows(len(x), fraction, self.seed)
        columns = self.input_names
        x_fit = pd.DataFrame(x[fit_rows], columns=columns)
        y_fit = pd.DataFrame(y[fit_rows], columns=self.output_names)
        seeds = [member_seed(self.seed, k) for k in range(count)]
        if self.threads > 1 and count > 1:
            self.members = self._fit_in_processes(x_fit, y_fit, seeds)
        else:
            self.members = [self._new_member(s).fit(x_fit, y_fit) for s in seeds]
        predictions = self._member_predictions(x[calibration])
        self.calibration = SpreadCalibration.fit(
            predictions.mean(axis=0), self._raw_std(predictions), y[calibration]
        )
        self.info = {
            "members": count,
            "n_fit": len(fit_rows),
            "n_calibration": len(calibration),
            "member_seeds": seeds,
            "member_epochs": [int(m.info.get("epochs", 0)) for m in self.members],
            "variance_scale_90": {
                name: float(s) for name, s in
                zip(self.output_names, self.calibration.variance_scale(), strict=True)
            },
        }  # fmt: skip

    def _predict(self, x: np.ndarray) -> np.ndarray:
        return self._member_predictions(x).mean(axis=0)

    def _predict_std(self, x: np.ndarray) -> np.ndarray:
        return self._ready_calibration().calibrated_std(
            self._raw_std(self._member_predictions(x))
        )

    def _save_state(self, directory: Path) -> None:
        for k, member in enumerate(self.members):
            member.save(directory / MEMBERS_FOLDER / str(k))
        with atomic_path(directory / CALIBRATION_FILE) as tmp:
            self._ready_calibration().save(tmp)

    def _load_state(self, directory: Path) -> None:
        from metacirc.surrogates.registry import load_surrogate

        count, _ = self._checked_settings()
        self.members = [load_surrogate(directory / MEMBERS_FOLDER / str(k), self.threads)
                        for k in range(count)]  # fmt: skip
        self.calibration = SpreadCalibration.load(directory / CALIBRATION_FILE)

    # ------------------------------------------------------------------ helpers
    def _new_member(self, seed: int) -> Surrogate:
        from metacirc.surrogates.registry import build_surrogate

        return build_surrogate(MEMBER_METHOD, self.inputs, self.output_names,
                               self.member_settings(), seed=seed, threads=1)  # fmt: skip

    def _fit_in_processes(
        self, x_fit: pd.DataFrame, y_fit: pd.DataFrame, seeds: list[int]
    ) -> list[Surrogate]:
        """Members fitted side by side in ``threads`` worker processes, read back here."""
        from metacirc.surrogates.registry import load_surrogate

        with tempfile.TemporaryDirectory(prefix="nn_ensemble_") as scratch:
            job_files = []
            for k, seed in enumerate(seeds):
                job = {"inputs": list(self.inputs), "outputs": self.output_names,
                       "settings": self.member_settings(), "seed": seed, "x": x_fit,
                       "y": y_fit, "directory": str(Path(scratch) / str(k))}  # fmt: skip
                job_files.append(Path(scratch) / f"member_{k}.pkl")
                with open(job_files[-1], "wb") as handle:
                    pickle.dump(job, handle, protocol=pickle.HIGHEST_PROTOCOL)
            with ThreadPoolExecutor(max_workers=min(self.threads, len(seeds))) as pool:
                list(pool.map(_run_worker, job_files))
            return [load_surrogate(Path(scratch) / str(k), self.threads)
                    for k in range(len(seeds))]  # fmt: skip

    def compiled_predictor(self):  # -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
        """Mean and calibrated standard deviation of every output at physical inputs
        ``(B, d)`` (arrays, physical units), all members in one compiled TensorFlow call:
        for a sampler that asks thousands of times (:meth:`predict` and
        :meth:`predict_std` each run every member through Keras and pandas)."""
        import tensorflow as tf

        if not self.members:
            raise RuntimeError("nn_ensemble: the surrogate has not been fitted")
        forwards = [member.tensorflow_forward() for member in self.members]
        compiled = tf.function(lambda x: tf.stack([forward(x) for forward in forwards]),
                               reduce_retracing=True)
        calibration = self._ready_calibration()

        def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            members = compiled(tf.constant(x, tf.float32)).numpy().astype(float)
            return members.mean(axis=0), calibration.calibrated_std(self._raw_std(members))

        return predict

    def _member_predictions(self, x: np.ndarray) -> np.ndarray:
        """Member predictions (members, n, m), physical units."""
        if not self.members:
            raise RuntimeError("nn_ensemble: the surrogate has not been fitted")
        return np.stack([np.asarray(m._predict(x), dtype=float).reshape(len(x), -1)
                         for m in self.members])  # fmt: skip

    @staticmethod
    def _raw_std(members: np.ndarray) -> np.ndarray:
        return members.std(axis=0, ddof=1) if len(members) > 1 else np.zeros(members.shape[1:])

    def _ready_calibration(self) -> SpreadCalibration:
        if self.calibration is None:
            raise RuntimeError("nn_ensemble: the surrogate has not been fitted")
        return self.calibration

    def _checked_settings(self) -> tuple[int, float]:
        s = self.settings
        missing = [k for k in ("members", "calibration_fraction") if k not in s]
        if missing:
            raise SurrogateInputError(f"nn_ensemble: missing setting(s) {missing}")
        count, fraction = int(s["members"]), float(s["calibration_fraction"])
        if count < 2:
            raise SurrogateInputError(f"nn_ensemble: members must be >= 2, got {s['members']}")
        if not 0.0 < fraction < 1.0:
            raise SurrogateInputError(
                f"nn_ensemble: calibration_fraction must lie in (0, 1), got {fraction}"
            )
        return count, fraction


if __name__ == "__main__":  # a worker process of EnsembleSurrogate._fit_in_processes
    fit_member_job(sys.argv[1])
