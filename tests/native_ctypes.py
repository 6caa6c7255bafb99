"""The tests' door to the C law: ``native/controller_ctypes.py`` loaded as a module, and the
compiled library (shared by the tests that call the C directly)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def load():
    """``native/controller_ctypes.py`` as the module ``controller_ctypes``."""
    spec = importlib.util.spec_from_file_location("controller_ctypes",
                                                  ROOT / "native" / "controller_ctypes.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def library():
    """(the module, the compiled law's ctypes.CDLL); the test is skipped without a compiler."""
    cc = load()
    if cc.compiler() is None:
        pytest.skip("no C compiler on this machine")
    return cc, cc.Library(cc.build()[0]).lib
