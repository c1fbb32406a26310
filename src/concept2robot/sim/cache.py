"""Generated asset files (URDFs), written once per content into the temp directory."""
from __future__ import annotations

import hashlib
import os
import tempfile


def write_cached(name: str, text: str, ext: str, subdir: str = "assets") -> str:
    """Path of a file holding ``text``; written atomically the first time, reused after."""
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    cache = os.path.join(tempfile.gettempdir(), "concept2robot", subdir)
    os.makedirs(cache, exist_ok=True)
    path = os.path.join(cache, f"{name}_{digest}.{ext}")
    if not os.path.exists(path):
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    return path
