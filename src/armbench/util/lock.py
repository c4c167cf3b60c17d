"""One writer per output folder: a lock file naming its holder.

:func:`folder_lock` creates ``FOLDER/.armbench.lock`` atomically (a complete file is
hard-linked into place, so it either exists whole or not at all) holding the writer's pid,
host, process start time and command. A second writer finds it and is refused with one
line naming the holder. A lock whose holder is gone (its host is this one and its pid is
not running, or runs a process started at another time: a reused pid) is *stale*: it is
taken over, with a note. The lock is removed when the writer is done (also on an error or
an interrupt); a SIGKILL leaves it behind, stale, and the next writer takes it over.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from armbench.util.errors import ValidationError

__all__ = ["LOCK", "FolderBusyError", "folder_lock", "pid_alive", "refuse_links"]

LOCK = ".armbench.lock"
_HELD: set[str] = set()  # the locks this process holds (taken again by it: nested)


class FolderBusyError(ValidationError):
    """Another process is writing into the folder (``field``: the option naming it)."""


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux), or None."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def pid_alive(pid: int, start: str | None = None) -> bool:
    """Whether process ``pid`` runs on this host (a zombie does not); with ``start``, and
    where the start time can be read, it must also be the process started then."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        with open(f"/proc/{pid}/stat") as f:
            if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                return False
    except (OSError, IndexError):
        pass
    now = _start_time(pid)
    return not (start and now and now != start)


def refuse_links(path: str | os.PathLike[str], field: str, root: Path | None = None) -> Path:
    """``path`` itself, refused (ValidationError naming it) when it, or a folder between
    ``root`` and it, is a symbolic link: a link planted inside an output folder would send
    the writes elsewhere. Without ``root``, only ``path`` itself is checked."""
    p = Path(path)
    chain = [p]
    if root is not None:
        try:
            rel = p.relative_to(root)
        except ValueError:
            rel = None
        if rel is not None:
            q = root
            for part in rel.parts[:-1]:
                q = q / part
                chain.append(q)
    for q in chain:
        if q.is_symlink():
            raise ValidationError(
                field,
                f"{q} is a symbolic link (to {os.readlink(q)}): refusing to write through it; "
                "remove it or choose another folder",
            )
    return p


def _holder_text(h: dict[str, Any]) -> str:
    since = f" since {h['started']}" if h.get("started") else ""
    return f"pid {h.get('pid')} on {h.get('host')}{since}"


def _took_over(d: Path, holder: dict[str, Any]) -> str:
    return f"took over the lock of {d}, left by a process that ended ({_holder_text(holder)})"


def _read(path: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def _stale(h: dict[str, Any]) -> bool:
    if h.get("host") != socket.gethostname():
        return False  # another machine's process: cannot tell, so it holds the folder
    try:
        pid = int(h["pid"])
    except (KeyError, TypeError, ValueError):
        return True  # damaged lock of this host: nobody can hold it
    start = h.get("start")
    return not pid_alive(pid, str(start) if start else None)


@contextmanager
def folder_lock(
    folder: str | os.PathLike[str],
    field: str = "--out",
    note: Callable[[str], Any] | None = None,
) -> Iterator[Path]:
    """Hold ``folder``'s lock for the block (the folder is created; when this made it and
    it is empty again at the end, it is removed). A live holder: :class:`FolderBusyError`
    naming ``field``, the folder and the holder; a stale one: taken over, ``note(text)``
    told."""
    d = Path(folder)
    made = not d.exists()
    d.mkdir(parents=True, exist_ok=True)
    path = d / LOCK
    refuse_links(path, field)
    me = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "start": _start_time(os.getpid()),
        "started": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join(sys.argv)[:500],
    }
    key = str(path.resolve())
    if key in _HELD:  # this process holds it already (a tuning's held-out batch)
        yield path
        return
    owner = True
    fd, tmp = tempfile.mkstemp(prefix=".armbench.lock.", suffix=".tmp", dir=d)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(me, f)
        for _attempt in range(3):
            try:
                os.link(tmp, path)
                break
            except FileExistsError:
                holder = _read(path)
                if holder is None:
                    continue  # released meanwhile: try again
                if not _stale(holder):
                    raise FolderBusyError(
                        field,
                        f"{d} is being written by another armbench process "
                        f"({_holder_text(holder)}; lock file {path}): wait for it to end, "
                        "or choose another folder",
                    ) from None
                # stale: move it aside (one taker wins the rename), then link ours
                aside = d / f".armbench.lock.stale-{os.getpid()}"
                try:
                    os.replace(path, aside)
                    os.unlink(aside)
                except FileNotFoundError:
                    continue
                if note is None:
                    print(f"note: {_took_over(d, holder)}", file=sys.stderr)
                else:
                    note(_took_over(d, holder))
        else:
            raise FolderBusyError(field, f"{d}: could not take its lock file {path}")
    finally:
        os.unlink(tmp)
    _HELD.add(key)
    try:
        yield path
    finally:
        _HELD.discard(key)
        if owner and (_read(path) or {}).get("pid") == me["pid"]:
            path.unlink(missing_ok=True)
        if made and owner:
            try:
                d.rmdir()  # nothing was written: leave nothing behind
            except OSError:
                pass
