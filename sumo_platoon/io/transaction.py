"""A run folder as a transaction: a lock, a staging folder beside it, one move into place.

A command never writes into the folder it was given (``--out``) while it
works.  :class:`FolderTransaction` takes a lock beside the folder, checks
what is there, and hands out a fresh staging folder next to it
(``.NAME.staging-XXXX``, on the same file system).  :meth:`~FolderTransaction.commit`
flushes every file of the staging folder to disk and moves it into place in
one step (Linux ``renameat2(RENAME_EXCHANGE)`` when the folder already
exists, so the name always holds either the old run or the new one, whole);
:meth:`~FolderTransaction.abort` throws the staging folder away and leaves the
old folder untouched (a scenario that was refused).

The rules for what is there already:

- nothing, or an empty folder: the run goes ahead;
- a folder holding the marker file (``summary.json`` for a run folder): refused
  unless ``force``, which replaces it whole;
- a file, or a folder with other things in it: refused, ``force`` or not (it
  is not ours to delete).

The lock is ``.NAME.lock`` beside the folder, an advisory ``flock`` held for
the whole transaction: the kernel drops it when its holder dies, so a killed
run never leaves a folder locked.  Staging folders that a killed run left
behind are removed by the next transaction on the same folder.
"""
from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import secrets
import shutil
import threading
from pathlib import Path

from .files import flushed_at_commit


class RunFolderError(Exception):
    """A folder a command cannot write into as asked (exists, is a file, is locked, cannot be created).

    ``str(exc)`` is one line naming the folder and what to do.
    """


def _read_pid(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 32).decode(errors="replace").strip() or "?"
    except OSError:
        return "?"


class FolderLock:
    """An exclusive ``flock`` on ``.NAME.lock`` beside ``target``; the file holds the holder's pid."""

    def __init__(self, target: Path):
        self.target = Path(target)
        self.path = self.target.parent / f".{self.target.name}.lock"
        self.fd: int | None = None

    def acquire(self) -> None:
        """Take the lock or raise :class:`RunFolderError` naming the process that holds it."""
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise RunFolderError(f"{self.target}: cannot create its lock file {self.path.name} "
                                     f"({exc.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _read_pid(fd)
                os.close(fd)
                raise RunFolderError(f"{self.target}: another run (pid {holder}) is writing this folder; "
                                     "wait for it to end or choose another --out") from None
            # the previous holder removes the file when it lets go: a lock on a removed file locks nothing
            try:
                if os.stat(self.path).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd

    def release(self) -> None:
        """Remove the lock file, then let go (in that order: see :meth:`acquire`)."""
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass
        os.close(self.fd)
        self.fd = None


def lock_holder(target) -> str | None:
    """The pid of the process that holds the lock of ``target`` (it is writing the folder); None: nobody.

    Only looks: the lock file is not created, and is let go at once.
    """
    path = FolderLock(target_path(target)).path
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _read_pid(fd)
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def target_path(path) -> Path:
    """The absolute folder a path names (a symbolic link is followed: the folder it points to is replaced)."""
    p = Path(os.path.abspath(os.path.expanduser(str(path))))
    return Path(os.path.realpath(p)) if p.is_symlink() else p


def _holds_cwd(target: Path) -> bool:
    """Whether ``target`` is the working folder or one of the folders above it."""
    try:
        here = Path(os.path.realpath(os.getcwd()))
    except OSError:   # the working folder is gone already
        return False
    real = Path(os.path.realpath(target))
    return real == here or real in here.parents


def check_target(target: Path, *, force: bool, marker: str, what: str) -> None:
    """Raise :class:`RunFolderError` unless ``target`` may be written (see the module's rules)."""
    if target.exists() and _holds_cwd(target):
        raise RunFolderError(f"{target}: is the working folder, or one above it: the {what} would "
                             "replace it under your shell: choose a new folder, e.g. --out run")
    if not target.exists():
        if target.is_symlink():
            raise RunFolderError(f"{target}: is a broken symbolic link; choose another --out")
        return
    if not target.is_dir():
        raise RunFolderError(f"{target}: exists and is a file, not a folder; choose another --out")
    try:
        entries = [e.name for e in os.scandir(target)]
    except OSError as exc:
        raise RunFolderError(f"{target}: cannot be read ({exc.strerror}); choose another --out") from None
    if not entries:
        return
    if marker in entries:
        if not force:
            raise RunFolderError(f"{target}: holds a {what} already; --force replaces it whole, "
                                 "or choose another --out")
        return
    raise RunFolderError(f"{target}: exists and is not a {what} (no {marker}); choose another --out "
                         "(--force replaces only a " + what + ")")


def _stale(parent: Path, name: str, kind: str) -> list[Path]:
    try:
        return sorted(p for p in parent.iterdir() if p.name.startswith(f".{name}.{kind}-"))
    except OSError:
        return []


def _renameat2_exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        swap = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if swap(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _new_folder(parent: Path, prefix: str) -> Path:
    """A new folder ``prefix`` + random letters, with the permissions of an ordinary ``mkdir`` (umask applied)."""
    while True:
        path = parent / (prefix + secrets.token_hex(4))
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue


def fsync_tree(root: Path) -> None:
    """Flush every file and folder below ``root`` (``root`` included) to disk.

    The files are flushed all at once (one thread each, up to :data:`FLUSHERS`): the file system then writes
    them out together, where one after the other each would wait for the disk.
    """
    folders, files = [], []
    for folder, dirs, names in os.walk(root):
        folders.append(folder)
        files += [p for p in (os.path.join(folder, name) for name in names) if not os.path.islink(p)]
    _fsync_all(files)
    for folder in folders:
        fsync_dir(Path(folder))


#: Threads that flush a folder's files to disk at once.
FLUSHERS = 16


def _fsync_all(paths: list[str]) -> None:
    """``fsync`` every file of ``paths``, several at a time; the first error is raised once all are done."""
    todo, errors = list(reversed(paths)), []

    def flush() -> None:
        while True:
            try:
                path = todo.pop()
            except IndexError:
                return
            try:
                fd = os.open(path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            except OSError as exc:
                errors.append(exc)

    if len(paths) < 2:
        flush()
    else:
        threads = [threading.Thread(target=flush, daemon=True) for _ in range(min(FLUSHERS, len(paths)))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    if errors:
        raise errors[0]


def fsync_dir(path: Path) -> None:
    """Flush a folder's entries (a rename inside it) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:   # some file systems cannot sync a folder; the rename still happened
        pass
    finally:
        os.close(fd)


def _drop_leftovers(folder: Path) -> None:
    """The locks and staging folders of transactions inside ``folder`` (a compare folder's model runs) that a
    killed process left: a folder moved into place holds none."""
    for p in folder.iterdir():
        hidden = p.name.startswith(".")
        if hidden and p.name.endswith(".lock") and p.is_file():
            p.unlink()
        elif hidden and (".staging-" in p.name or ".old-" in p.name) and p.is_dir():
            shutil.rmtree(p, ignore_errors=True)


def writable_folder(path, option: str) -> Path:
    """The folder ``path`` of an option (``plot --out``), made if needed; :class:`RunFolderError` if it cannot be."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"{option} {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
        why = f"{blocking} is a file" if blocking is not None else exc.strerror
        raise RunFolderError(f"{option} {path}: cannot be created ({why})") from None
    if not os.access(path, os.W_OK):
        raise RunFolderError(f"{option} {path}: is read-only")
    return path


class FolderTransaction:
    """Write a folder in a staging folder beside it and move it into place at the end.

    ``begin()`` returns the staging folder; then ``commit()`` or ``abort()``;
    ``release()`` (always, in a ``finally``) lets the lock go.  ``marker`` is
    the file that makes a folder one of ours (``summary.json``), ``what`` its
    name in messages.
    """

    def __init__(self, target, *, force: bool = False, marker: str = "summary.json", what: str = "run folder"):
        self.target = target_path(target)
        self.force, self.marker, self.what = force, marker, what
        self.lock = FolderLock(self.target)
        self.staging: Path | None = None

    def begin(self) -> Path:
        """Check the target, take the lock, clean what a killed run left, make the staging folder."""
        check_target(self.target, force=self.force, marker=self.marker, what=self.what)
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunFolderError(f"{self.target}: cannot create the folder it goes in ({exc.strerror}: "
                                 f"{exc.filename})") from None
        self.lock.acquire()
        try:
            check_target(self.target, force=self.force, marker=self.marker, what=self.what)  # now under the lock
            self._recover()
            self.staging = _new_folder(parent, f".{self.target.name}.staging-")
            flushed_at_commit(self.staging)   # its files are flushed to disk by commit(), all at once
        except OSError as exc:
            self.lock.release()
            raise RunFolderError(f"{self.target}: cannot write beside it ({exc.strerror})") from None
        except BaseException:
            self.lock.release()
            raise
        return self.staging

    def _recover(self) -> None:
        """Under the lock, leftovers of a killed transaction: put a moved-away folder back, drop staging."""
        parent, name = self.target.parent, self.target.name
        old = [p / "run" for p in _stale(parent, name, "old") if (p / "run").is_dir()]
        if old and not self.target.exists():
            os.rename(old[-1], self.target)
        for p in _stale(parent, name, "old") + _stale(parent, name, "staging"):
            shutil.rmtree(p, ignore_errors=True)

    def commit(self) -> Path:
        """Drop stray part files, flush the staging folder to disk and move it into place; return the folder.

        A second commit does nothing.
        """
        staging = self.staging
        if staging is None:
            return self.target
        for part in staging.rglob("*.part"):
            part.unlink()
        _drop_leftovers(staging)
        fsync_tree(staging)
        if self.target.exists():
            if not _renameat2_exchange(staging, self.target):
                old = _new_folder(self.target.parent, f".{self.target.name}.old-")
                os.rename(self.target, old / "run")
                os.rename(staging, self.target)
                staging = old
            shutil.rmtree(staging, ignore_errors=True)   # the old folder, now under the staging name
        else:
            os.rename(staging, self.target)
        fsync_dir(self.target.parent)
        flushed_at_commit(self.staging, False)
        self.staging = None
        return self.target

    def abort(self) -> None:
        """Throw the staging folder away; the target stays as it was."""
        if self.staging is not None:
            shutil.rmtree(self.staging, ignore_errors=True)
            flushed_at_commit(self.staging, False)
            self.staging = None

    def release(self) -> None:
        """Let the lock go (after commit or abort; a staging folder still there is thrown away)."""
        self.abort()
        self.lock.release()
