"""snn-rat: a neuromorphic robot that learns, like a rat, that a colour predicts a bump.

The package is light to import; heavy dependencies (brian2, pybullet, cv2, matplotlib) load
only in the modules that own them.
"""

__version__ = "0.1.0"


def run_experiment(*args, **kwargs):
    """Run an experiment file into a run folder; see :func:`snn_rat.experiment.run_experiment`."""
    from .experiment import run_experiment as _run

    return _run(*args, **kwargs)


def load_run(folder):
    """Load a saved run folder; see :func:`snn_rat.record.load_run`."""
    from .record import load_run as _load

    return _load(folder)
