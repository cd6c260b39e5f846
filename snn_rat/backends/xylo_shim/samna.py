"""A stand-in for ``samna``, installed only into the Xylo side environment (by
:func:`snn_rat.backends.xylo_env.make_env`, as ``samna/__init__.py`` in its
site-packages; never on the project's own path).

``samna``'s package on the package index only downloads the real one when imported, which
fails without that network; Rockpool 3.1 imports ``samna`` unguarded in
``rockpool.devices.xylo.syns65302`` (and elsewhere) for its hardware kits, so
``rockpool.devices.xylo`` does not import without some ``samna``.  This one lets those
imports through: every attribute and submodule is a placeholder class, and making or
calling one raises (no hardware, no configuration objects).  ``XyloSim.from_specification``
of the Xylo Audio 2 core never touches it.
"""

import importlib.abc
import importlib.machinery
import sys
import types

__snn_rat_shim__ = True


class _Placeholder(type):
    def __getattr__(cls, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return _placeholder(f"{cls.__name__}.{name}")

    def __call__(cls, *args, **kwargs):
        raise RuntimeError(f"{cls.__name__}: samna is a stand-in in this environment (no Xylo hardware support)")

    def __getitem__(cls, item):
        return cls


def _placeholder(name):
    return _Placeholder(name, (), {})


class _Module(types.ModuleType):
    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return _placeholder(f"{self.__name__}.{name}")


class _Finder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, fullname, path, target=None):
        if fullname.startswith(__name__ + "."):
            return importlib.machinery.ModuleSpec(fullname, self, is_package=True)
        return None

    def create_module(self, spec):
        mod = _Module(spec.name)
        mod.__path__ = []
        return mod

    def exec_module(self, module):
        pass


sys.meta_path.insert(0, _Finder())
__path__ = []
__version__ = "0.0.0+snn-rat-shim"


def __getattr__(name):
    if name.startswith("__"):
        raise AttributeError(name)
    return _placeholder(f"samna.{name}")
