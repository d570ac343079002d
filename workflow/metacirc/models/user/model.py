"""A model of the user's own, named by a study entry's ``simulator:`` block.

:class:`UserModel` runs the block's simulator behind the :class:`~metacirc.models.base.Model`
contract (inputs in; outputs, ``status`` and ``reason`` per sample out) by the route its
block asks for (:mod:`metacirc.models.user.routes`); :func:`build_user_model` makes it from
a study entry's settings, with the folders of :func:`~metacirc.models.user.build.user_paths`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from metacirc.models.base import OK, Model
from metacirc.models.user.build import environment_python, user_paths
from metacirc.models.user.routes import BatchedRoute, CommandRoute, PerSampleRoute, WarnOnce
from metacirc.models.user.spec import SimulatorSpec, parse_simulator
from metacirc.models.user.worker import load_callable
from metacirc.parameters import ParameterSpace, load_parameter_space


class UserModel(Model):
    """A user model: its parameter space and its ``simulator:`` block.

    ``entry`` is the study entry's key; ``build_dir`` the folder of its build
    (``{build}``); ``env_python`` its environment's interpreter (``None``: the workflow's
    own); ``work_root`` where the program's scratch folders go; ``threads`` how many worker
    processes (per-sample callable) or program calls (command) run at once. ``workdir`` is
    the folder that relative paths of the block are relative to.
    """

    name = "user"

    def __init__(self, space: ParameterSpace, spec: SimulatorSpec, entry: str,
                 build_dir: str | Path, env_python: str | None, work_root: str | Path,
                 threads: int = 1, workdir: str | Path = ".") -> None:
        self.name = space.name  # a user model is named by its space file
        super().__init__(space)
        self.spec, self.entry, self.threads = spec, entry, max(1, int(threads))
        self.build_dir, self.work_root = Path(build_dir), Path(work_root)
        self.env_python = env_python
        workdir = Path(workdir).resolve()
        self.warn = WarnOnce()
        if spec.command is not None:
            self.route: Any = CommandRoute(space, spec, entry, self.build_dir,
                                           env_python or sys.executable, self.work_root, workdir,
                                           self.threads, self.warn)
        elif not spec.batched:
            self.route = PerSampleRoute(space, spec.callable, workdir, self.threads, env_python,
                                        self.warn)
        else:
            target = load_callable(spec.callable, workdir)
            if isinstance(target, type) and issubclass(target, Model):
                inner = _instantiate(target, space)
                self.route = BatchedRoute(space, inner.simulate, False, "the model", self.warn)
            else:
                self.route = BatchedRoute(space, target, True, "the callable", self.warn)

    @property
    def runs_whole_shard(self) -> bool:
        """Whether a shard should reach :meth:`simulate` in one batch: a program is called
        once per shard, or once per ``chunk_size`` rows of it, not once per batch."""
        return self.spec.command is not None

    def simulate(self, inputs: pd.DataFrame) -> pd.DataFrame:
        """As :meth:`Model.simulate`; the index of ``inputs`` gives the sample ids (integers;
        otherwise the rows are numbered from 0) that the simulator sees."""
        values, status, reason = self.checked_inputs(inputs)
        n = len(status)
        index = inputs.index
        ids = (index.to_numpy().astype(np.int64) if pd.api.types.is_integer_dtype(index)
               else np.arange(n, dtype=np.int64))
        valid = np.flatnonzero(status == OK)
        columns = {c: np.full(n, np.nan) for c in self.space.output_columns}
        if valid.size:
            outcome = self.route.run(ids[valid], {k: v[valid] for k, v in values.items()})
            status[valid], reason[valid] = outcome.status, outcome.reason
            for column in columns:
                columns[column][valid] = outcome.columns[column]
        table = pd.DataFrame(columns, index=inputs.index)
        table.loc[status != OK, self.space.output_columns] = np.nan
        table["status"] = status.astype(str)
        table["reason"] = reason.astype(str)
        return table

    def _simulate(self, values: dict[str, np.ndarray]):
        """Unused: :meth:`simulate` runs the route itself (it needs the sample ids)."""
        raise NotImplementedError("UserModel.simulate runs its simulator directly")

    def close(self) -> None:
        """Stop the worker processes of a per-sample callable (also done at exit; every
        route has ``close``, a no-op where nothing outlives a run)."""
        self.route.close()


def _instantiate(cls: type[Model], space: ParameterSpace) -> Model:
    """A Model subclass built with ``space``; one without its own ``name`` takes the space's."""
    if getattr(cls, "name", None) is None:
        cls = type(cls.__name__, (cls,), {"name": space.name, "__module__": cls.__module__})
    return cls(space)


def build_user_model(settings: Any, threads: int = 1, workdir: str | Path = ".") -> UserModel:
    """The :class:`UserModel` of a study entry's settings (``metacirc.study.entries.ModelSettings``
    with a ``simulator`` block); ``threads`` is the job's thread count."""
    raw = settings.simulator
    entry = settings.name
    if raw is None:
        raise ValueError(f"study entry {entry!r} has no simulator: block")
    field = f"config field models.{entry}.simulator"
    spec = parse_simulator(raw, field)
    if not settings.space_file:
        raise ValueError(f"config field models.{entry}.space_file: a user model needs one")
    space = load_parameter_space(Path(workdir) / settings.space_file).with_options(
        settings.options, f"config field models.{entry}.options"
    )
    paths = user_paths(entry, workdir)
    env_python = (str(environment_python(paths["env"]).absolute())
                  if spec.environment is not None else None)
    return UserModel(space, spec, entry, paths["build"], env_python, paths["work"], threads,
                     workdir)
