"""hhv: formal verification of hierarchical hybrid control systems.

The front end reads spec files into typed hybrid automata
(:func:`hhv.load`); :mod:`hhv.check` runs the analyses on their properties.
"""

__version__ = "0.1.0"


def load(path, import_root=None, text=None):
    """Parse and elaborate a spec file; see :func:`hhv.lang.loader.load`."""
    from hhv.lang.loader import load as _load

    return _load(path, import_root=import_root, text=text)
