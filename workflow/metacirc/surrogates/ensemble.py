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

The members are trained together as one stacked network
(:mod:`metacirc.surrogates.stacked`): one compiled epoch runs every member's steps as
batched matrix products, each member with its own initial weights, validation split,
batch order, Adam state and early stopping, as if fitted alone (its test predictions lie
within about 1e-6 of the ``nn`` fit of its seed); then each member's weights go into an
ordinary ``nn`` network. The members are split into stacks of at most :data:`STACK_SIZE`
consecutive members by their number alone, never by ``threads``: on some CPUs a member's
last bits depend on the size of the stack it is trained in (oneDNN picks its kernels by the
shape; on AMD EPYC a member of a stack of two ends about 1e-7 away from the same member
trained alone), so a grouping by ``threads`` would make the fit depend on ``--cores``.
With ``threads = 1`` the stacks run one after the other in this process; with more, side
by side, each on one TensorFlow thread in a worker process of its own (the step is bound by
its arithmetic, which side-by-side processes share out better than TensorFlow's threads
within a step of these small matrices). Either way the fit does not depend on ``threads``.

Saved state: ``members/<k>/`` (each a saved ``nn`` surrogate, with its own fit time) and
``calibration.npz``; the spec's ``info`` holds no time, so identical fits save identical files.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from metacirc.io import atomic_path
from metacirc.study.seeds import derive_seed
from metacirc.surrogates.base import BatchedPredictor, Surrogate, SurrogateInputError
from metacirc.surrogates.calibration import SpreadCalibration

MEMBER_METHOD = "nn"
#: The most members trained as one stack; an ensemble of more is split into
#: ceil(members / STACK_SIZE) stacks of consecutive members (:func:`member_stacks`). The
#: default ensemble (5 members) is one stack.
STACK_SIZE = 5
MEMBERS_FOLDER = "members"
CALIBRATION_FILE = "calibration.npz"
#: settings of the ensemble itself; every other setting is the members' (method nn)
ENSEMBLE_SETTINGS = ("members", "calibration_fraction", "sizes")


def member_seed(seed: int, k: int) -> int:
    """The seed of member ``k`` of an ensemble of seed ``seed``."""
    return derive_seed(seed, "member", str(k))


def calibration_rows(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded, sorted indices of the fitting and calibration rows of ``n`` training rows:
    ``round(fraction·n)`` held out, at least one, and at least two left to fit."""
    if n < 3:
        raise SurrogateInputError(
            f"nn_ensemble: {n} training rows; at least 3 are needed (2 to fit, 1 to calibrate)"
        )
    order = np.random.default_rng(derive_seed(seed, "calibration")).permutation(n)
    n_calibration = min(n - 2, max(1, round(fraction * n)))
    return np.sort(order[n_calibration:]), np.sort(order[:n_calibration])


def member_stacks(members: int) -> list[np.ndarray]:
    """The member indices of each stack: ``members`` split into ceil(members /
    :data:`STACK_SIZE`) runs of consecutive members, as even as they go; the same whatever
    the fit's threads."""
    count = -(-members // STACK_SIZE)
    return [g for g in np.array_split(np.arange(members), count) if len(g)]


def fit_members_job(job_file: str | Path) -> None:
    """Fit the group of members described by the pickled job ``job_file`` as one stack on
    one TensorFlow thread and save member ``k`` in ``<directory>/<k>`` (what a worker
    process runs)."""
    with open(job_file, "rb") as handle:
        job = pickle.load(handle)  # written by EnsembleSurrogate._fit_in_processes
    ensemble = EnsembleSurrogate(job["inputs"], job["outputs"], job["settings"], job["seed"],
                                 threads=1)  # fmt: skip
    members = ensemble._stacked_members(job["x"], job["y"], job["seeds"])
    for k, member in zip(job["members"], members, strict=True):
        member.save(Path(job["directory"]) / str(k))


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

    def predict_raw_std(self, X: pd.DataFrame) -> pd.DataFrame:
        """The members' raw standard deviation (``ddof = 1``), before calibration."""
        return self.predict_std(X, calibrated=False)

    def member_surrogates(self) -> list[Surrogate] | None:
        """The fitted ``nn`` members (``None`` before the fit)."""
        return list(self.members) or None

    def spread_calibration(self) -> SpreadCalibration | None:
        """The split-conformal calibration of the members' spread (``None`` before the fit)."""
        return self.calibration

    def batched_predictor(self) -> BatchedPredictor | None:
        """All members in one compiled TensorFlow call (:meth:`compiled_predictor`)."""
        return self.compiled_predictor()

    def numpy_predictor(self, dtype: type = np.float64) -> BatchedPredictor | None:
        """All members in one NumPy pass (:func:`~metacirc.surrogates.numpy_forward.
        ensemble_forward`) where every member is a plain dense network, else ``None``."""
        from metacirc.surrogates.numpy_forward import ensemble_forward, supports_numpy_forward

        if not self.members or not all(supports_numpy_forward(m) for m in self.members):
            return None
        return ensemble_forward(self, dtype)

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
        seeds = [member_seed(self.seed, k) for k in range(count)]
        self.members = self._fit_members(x[fit_rows], y[fit_rows], seeds)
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

    def _fit_members(self, x: np.ndarray, y: np.ndarray, seeds: list[int]) -> list[Surrogate]:
        """The ``nn`` members of ``seeds`` fitted on ``x`` (n, d) and ``y`` (n, m), physical
        units, in the stacks of :func:`member_stacks`: one after the other here
        (``threads = 1``), or side by side in worker processes of one TensorFlow thread each
        (so that a stack runs on one thread whatever ``threads``, as here)."""
        stacks = member_stacks(len(seeds))
        if self.threads > 1 and len(seeds) > 1:
            return self._fit_in_processes(x, y, seeds, stacks)
        return [member for stack in stacks
                for member in self._stacked_members(x, y, [seeds[k] for k in stack])]

    def _stacked_members(self, x: np.ndarray, y: np.ndarray, seeds: list[int]) -> list[Surrogate]:
        """The members of ``seeds`` trained together in this process
        (:func:`~metacirc.surrogates.stacked.train_stacked_networks`), physical units.

        Each member is set up as an ``nn`` fit sets itself up: the output scaler of the
        fitting rows, then the network initialised from the member's seed. Each member's
        ``fit_seconds`` is its share (1/M) of the stack's fit time (s)."""
        from metacirc.surrogates.nn import dense_network
        from metacirc.surrogates.scaling import OutputScaler
        from metacirc.surrogates.stacked import train_stacked_networks
        from metacirc.surrogates.tensorflow_setup import configure_tensorflow, seed_everything

        start = time.perf_counter()
        configure_tensorflow(self.threads)
        settings = self.member_settings()
        scaler = OutputScaler.fit(y, log_positive=bool(settings["log_outputs"]))
        members = [self._new_member(seed) for seed in seeds]
        for member, seed in zip(members, seeds, strict=True):
            seed_everything(seed)  # the initial weights of an nn fit of this seed
            member.output_scaler = replace(scaler)
            member.network = dense_network(x.shape[1], y.shape[1],
                                           list(settings["hidden_layers"]),
                                           settings["activation"])  # fmt: skip
        reports = train_stacked_networks(
            [member.network for member in members],
            members[0].input_scaler.transform(x),
            scaler.transform(y),
            settings,
            seeds,
        )
        seconds = (time.perf_counter() - start) / len(members)
        constant = [name for name, c in zip(self.output_names, scaler.constant, strict=True)
                    if c]  # fmt: skip
        for member, report in zip(members, reports, strict=True):
            member.info = {**report.as_dict(), "logged_outputs": int(scaler.logged.sum()),
                           "constant_outputs": constant}  # fmt: skip
            member.n_train, member.fit_seconds, member.fitted = len(x), seconds, True
        return members

    def _fit_in_processes(self, x: np.ndarray, y: np.ndarray, seeds: list[int],
                          groups: list[np.ndarray]) -> list[Surrogate]:
        """Each stack of ``groups`` (member indices) in a worker process of its own (one
        TensorFlow thread), at most ``threads`` at a time, read back here."""
        from metacirc.surrogates.registry import load_surrogate

        with tempfile.TemporaryDirectory(prefix="nn_ensemble_") as scratch:
            job_files = []
            for g, group in enumerate(groups):
                job = {"inputs": list(self.inputs), "outputs": self.output_names,
                       "settings": self.settings, "seed": self.seed, "x": x, "y": y,
                       "seeds": [seeds[k] for k in group], "members": [int(k) for k in group],
                       "directory": scratch}  # fmt: skip
                job_files.append(Path(scratch) / f"group_{g}.pkl")
                with open(job_files[-1], "wb") as handle:
                    pickle.dump(job, handle, protocol=pickle.HIGHEST_PROTOCOL)
            with ThreadPoolExecutor(max_workers=min(len(groups), self.threads)) as pool:
                list(pool.map(_run_worker, job_files))
            return [load_surrogate(Path(scratch) / str(k), self.threads)
                    for k in range(len(seeds))]  # fmt: skip

    def compiled_predictor(self) -> BatchedPredictor:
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
    fit_members_job(sys.argv[1])
