"""snn-rat: a neuromorphic robot that learns, like a rat, that a colour predicts a bump.

The package is light to import; heavy dependencies (brian2, pybullet, cv2, matplotlib) load
only in the modules that own them.
"""

__version__ = "0.1.0"
