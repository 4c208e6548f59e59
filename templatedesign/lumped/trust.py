"""Whether the on-disk cache may trust a file or folder: only its user may write it.

Compiled libraries in the cache are loaded into the process, so a cache that someone else can
write is code someone else can run here; as ssh does with its keys, a path owned by another user
or writable by group or others is not trusted.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["untrusted"]


def untrusted(path: Path) -> str | None:
    """Why the cache may not trust ``path`` (a file or folder), or ``None``.

    Parameters
    ----------
    path : Path
        A path that does not exist is trusted (it is created by this process).

    Returns
    -------
    str or None
        E.g. ``"owned by user 1000, not by you (0)"`` or ``"writable by group and others (mode
        0777)"``.
    """
    if os.name != "posix":  # pragma: no cover - no owner and mode bits to go by
        return None
    try:
        st = path.stat()
    except OSError:  # missing, or under a file: nothing to trust (its writers find out)
        return None
    if st.st_uid != os.getuid():
        return f"owned by user {st.st_uid}, not by you ({os.getuid()})"
    if st.st_mode & 0o022:
        who = " and ".join(
            w for w, bit in (("group", 0o020), ("others", 0o002)) if st.st_mode & bit
        )
        return f"writable by {who} (mode {st.st_mode & 0o7777:04o})"
    return None
