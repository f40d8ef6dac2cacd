"""Libraries the first follow or "what is this" would otherwise import mid-stream.

They are left out of Eva's start (SciPy's optimize, sparse graphs and k-d trees take half
a second to import), and imported here in a thread a session starts a second in
(app/session.py), so neither the start nor the first "follow me" waits for them:
importing the Hungarian assignment at the first tracked face cost the live loop a third
of a second of frames.
"""

from __future__ import annotations

import importlib
import threading

MODULES = ("scipy.optimize", "scipy.sparse.csgraph", "scipy.spatial")


def preload() -> None:
    for name in MODULES:
        importlib.import_module(name)


def preload_in_background() -> threading.Thread:
    thread = threading.Thread(target=preload, name="preload", daemon=True)
    thread.start()
    return thread
