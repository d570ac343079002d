"""A study's own models: the entries with a ``simulator:`` block.

The package, one module a step (import the module you need; this file imports nothing,
so that the light modules stay light):

- :mod:`~metacirc.models.user.spec`: the block's settings (:class:`SimulatorSpec`,
  :func:`parse_simulator`), their checks before any job (:func:`simulator_problems`,
  :func:`simulator_warnings`) and the placeholders of a command. Light: no numpy, pandas,
  numba or TensorFlow of its own.
- :mod:`~metacirc.models.user.build`: the program's build and the simulator's virtual
  environment, each made once per entry (rules build_simulator and build_environment), and
  the entry's folders (:func:`user_paths`). Light.
- :mod:`~metacirc.models.user.worker`: the worker processes of a per-sample callable, both
  sides of their pickle protocol; the child side runs as a script with the standard library
  only, possibly in the entry's own environment. Also :func:`load_callable`.
- :mod:`~metacirc.models.user.routes`: the routes a simulator runs by (batched callable,
  per-sample callable, command) and the checks of what it returns (:func:`collect_table`).
- :mod:`~metacirc.models.user.model`: :class:`UserModel`, the
  :class:`~metacirc.models.base.Model` of an entry, and :func:`build_user_model`.

What the rules need of a user entry (its markers, threads and requests) is in
workflow/rules/user_models_common.smk.
"""
