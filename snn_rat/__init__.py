"""snn-rat: a neuromorphic robot that learns, like a rat, that a colour predicts a bump.

The package is light to import; heavy dependencies (brian2, pybullet, cv2, matplotlib) load
only in the modules that own them.  The public API:

- :func:`run_experiment` runs an experiment file into a run folder;
- :func:`load_run` loads a run folder back as a typed result
  (:class:`snn_rat.results.store.Run`).
"""

__version__ = "0.1.0"


def run_experiment(*args, **kwargs):
    """Run an experiment file into a run folder; see :func:`snn_rat.experiment.run_experiment`."""
    from .experiment import run_experiment as run

    return run(*args, **kwargs)


def load_run(folder):
    """Load a saved run folder; see :func:`snn_rat.results.store.load_run`."""
    from .results.store import load_run as load

    return load(folder)
