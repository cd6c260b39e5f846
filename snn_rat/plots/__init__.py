"""Figures, drawn from saved runs only (never by re-running a simulation).

Shared drawing helpers live here; each task draws its own figures (its ``figures``
function calls the ``save_*`` of its module: :mod:`.world`, :mod:`.closed_loop`,
:mod:`.spatial`).  Each ``plot_*`` function takes a loaded
:class:`~snn_rat.results.store.Run` and an optional matplotlib ``Axes`` (or ``Figure`` for
multi-panel plots) and returns what it drew on.
"""

import matplotlib

matplotlib.use("Agg")  # figures are written to files; no display is needed
