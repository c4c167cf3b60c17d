"""What identifies this installation's code, for the caches built from it.

:func:`source_stamp` hashes every armbench source file's path, size and modification time
(a few milliseconds: no file is read), so any edit or upgrade gives another stamp;
:func:`cache_base` is where armbench keeps caches (``$XDG_CACHE_HOME/armbench``, else
``~/.cache/armbench``). The compiled kernels (:func:`armbench.util.jit.cache_root`) and the
controller listing (:mod:`armbench.control`) are cached under the stamp.
"""

from __future__ import annotations

import functools
import hashlib
import os

_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@functools.cache
def source_stamp() -> str:
    """16 hex digits over every ``.py`` file of the armbench package (path, size, time)."""
    h = hashlib.sha1()
    for folder, dirs, files in sorted(os.walk(_PACKAGE)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(folder, name)
                st = os.stat(path)
                rel = os.path.relpath(path, _PACKAGE)
                h.update(f"{rel}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()[:16]


def cache_base() -> str:
    """armbench's cache folder (not created here)."""
    home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(home, "armbench")
