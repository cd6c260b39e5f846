"""What decides the last bits of a float result on this machine: the platform fingerprint.

The same seed gives the same discrete outcomes (spikes, events, counts) everywhere, but a
float array is the same bytes only where the same code computes it: the same CPU
architecture, the same numpy and the SIMD loops it dispatches at run time, the same BLAS
and the kernels it picked for this CPU (``OPENBLAS_CORETYPE`` overrides that choice), and
the same Brian2 build flags (its generated code is compiled with ``-march=native``).
:func:`fingerprint` gathers these so that a recorded result says where it was made and a
check can tell whether a bit-for-bit comparison is meaningful.

Standard library and numpy only; the BLAS is read through ``threadpoolctl`` when it is
installed (it reads the version and core type from the loaded OpenBLAS itself), and
Brian2's build flags are added by the caller that has Brian2
(:func:`snn_rat.backends.brian2.build_fingerprint`).
"""

from __future__ import annotations

import os
import platform
import sys

import numpy as np

# environment variables that change which kernels run
ENVIRONMENT = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES")


def numpy_simd() -> dict:
    """numpy's compiled-in baseline and the dispatched SIMD groups that run on this CPU
    (after ``NPY_DISABLE_CPU_FEATURES``)."""
    try:
        from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__
    return {"baseline": list(__cpu_baseline__),
            "dispatched": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]}


def other_simd_groups() -> list[str]:
    """numpy's SIMD groups to turn off (``NPY_DISABLE_CPU_FEATURES``) for another dispatch
    on this CPU: the AVX-512 groups it runs, else AVX2 and FMA3; empty when it runs
    neither."""
    on = numpy_simd()["dispatched"]
    return [f for f in on if f.startswith("AVX512")] or [f for f in on if f in ("AVX2", "FMA3")]


def blas() -> list[dict]:
    """Every BLAS loaded in this process (numpy's, scipy's and OpenCV's once imported), each
    once, sorted: library, version and the core type its kernels were chosen for; empty
    without threadpoolctl."""
    try:
        import threadpoolctl
    except ImportError:
        return []
    keys = ("internal_api", "version", "architecture", "prefix")
    found = {tuple(str(info.get(k)) for k in keys) for info in threadpoolctl.threadpool_info()
             if info.get("user_api") == "blas"}
    return [dict(zip(keys, entry)) for entry in sorted(found)]


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else :func:`platform.processor`."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def fingerprint() -> dict:
    """The platform a float result depends on: machine, CPU, Python, numpy and its SIMD
    dispatch, every BLAS loaded so far (:func:`blas`: import scipy or OpenCV first to have
    theirs listed) with its core type, and the environment variables that change them."""
    return {
        "machine": platform.machine(),
        "system": platform.system(),
        "cpu": cpu_model(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numpy_simd": numpy_simd(),
        "blas": blas(),
        "libc": " ".join(platform.libc_ver()).strip(),
        "environment": {k: os.environ[k] for k in ENVIRONMENT if k in os.environ},
        "byteorder": sys.byteorder,
    }


def same_platform(a: dict, b: dict) -> bool:
    """Whether two fingerprints promise the same bits: equal in everything but the
    ``environment`` they were read under, whose effect (numpy's dispatch, the BLAS core
    type) the other fields already hold; an environment variable set to what the machine
    would pick anyway does not make another platform."""
    strip = lambda f: {k: v for k, v in f.items() if k != "environment"}  # noqa: E731
    return strip(a) == strip(b)


def differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """The keys (dotted) whose values differ between two fingerprints, with both values."""
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out += differences(x, y, f"{prefix}{key}.")
        elif x != y:
            out.append(f"{prefix}{key}: {x!r} != {y!r}")
    return out
