"""Output files and folders that are never half-written.

* :func:`write_atomic` writes one file: into a temporary file beside it, fsync, then rename over the
  target. A reader sees the old file or the new one, never a part.
* :class:`OutputFolder` writes a run's whole set of files: into a hidden staging folder beside the
  target, then swaps it in (one atomic ``renameat2(RENAME_EXCHANGE)`` on Linux), so the folder
  always holds one run's complete set, never new files beside an older run's. A failure or an
  interrupt before the swap removes the staging folder and leaves the previous set as it was; a signal
  during the swap is acted on after it (:func:`pus3sp.interrupts.deferred`), so the folder holds the
  old set or the new one, never a mix; a killed run's staging folder (named with its process id) is
  removed by the next run into the same place.

Every OS error while writing becomes an :class:`~pus3sp.errors.OutputError` naming the path.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import TracebackType

from pus3sp import interrupts
from pus3sp.errors import OutputError

STAGING_TAG = ".pus3sp-staging-"
RETIRED_TAG = ".pus3sp-retired-"
TEMP_TAG = ".pus3sp-tmp-"
#: Every file name a pus3sp command writes into an output folder: a folder holding nothing else is a
#: pus3sp output folder, which a new run may replace as a whole.
OUTPUT_NAMES = frozenset(
    {
        "case_study.csv",
        "case_study_columns.json",
        "summary.json",
        "fig3_driving_forces_config1.png",
        "fig4_driving_forces_config2.png",
        "fig5_platform_constraint_forces_config1.png",
        "fig6_platform_constraint_forces_config2.png",
        "fig7_external_and_spring_force_config2.png",
        "fig8_rod_forces_and_middle_leg_moment.png",
        "simulation.csv",
        "simulation_columns.json",
        "simulation_locked.csv",
        "events.json",
        "loads.csv",
        "law_check.csv",
        "shock_comparison.csv",
        "shock.png",
        "tracking.png",
        "regime.png",
        "inverse_dynamics.csv",
        "inverse_dynamics.parquet",
        "inverse_dynamics_columns.json",
        "workspace.npz",
        "workspace_schema.json",
        "workspace_singular_config1.png",
        "workspace_singular_config2.png",
        "workspace_lock_margin.png",
    }
)


def output_error(path: Path | str, exc: OSError, what: str = "cannot write") -> OutputError:
    """An OutputError naming ``path`` and the system's reason."""
    reason = exc.strerror or str(exc)
    return OutputError(f"{what} {str(path)!r}: {reason}")


def _usual_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(path: str | Path, writer: Callable[[Path], object]) -> Path:
    """Call ``writer(tmp_path)`` to produce the file, then atomically move it to ``path``.

    Raises:
        OutputError: the file cannot be created or written (the message names ``path``); an error
            of ``writer`` that is not an OSError propagates unchanged. No temporary file is left.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise OutputError(f"cannot write {str(path)!r}: it is a directory")
        parent = path.parent if str(path.parent) else Path(".")
        remove_stale(parent, path.name)
        fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name}{TEMP_TAG}{os.getpid()}-", suffix=".tmp")
        os.close(fd)
    except OutputError:
        raise
    except OSError as exc:
        raise output_error(path, exc, "cannot create") from None
    tmp_path = Path(tmp)
    try:
        writer(tmp_path)
        with open(tmp_path, "rb") as fh:  # on disk before the rename, so a crash leaves old or new, never half
            os.fsync(fh.fileno())
        os.chmod(tmp_path, _usual_mode())  # mkstemp makes 0600; give the file the usual permissions
        os.replace(tmp_path, path)
    except OSError as exc:
        tmp_path.unlink(missing_ok=True)
        raise output_error(path, exc) from None
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return write_atomic(path, lambda p: p.write_bytes(data))


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2 RENAME_EXCHANGE); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))  # as os.rename would; OutputFolder names the folder


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(parent: Path, name: str) -> list[Path]:
    """Remove staging/retired folders and temporary files of ``name`` in ``parent`` left by dead runs."""
    removed: list[Path] = []
    if not parent.is_dir():
        return removed
    for entry in parent.iterdir():
        if _is_stale(entry.name, name):
            if entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


def _is_stale(entry_name: str, name: str) -> bool:
    """True for a staging/retired folder or a temporary file of ``name`` whose writing process has died."""
    for tag in (STAGING_TAG, RETIRED_TAG, TEMP_TAG):
        prefix = f".{name}{tag}"
        if entry_name.startswith(prefix):
            pid = entry_name[len(prefix) :].split("-", 1)[0]
            return pid.isdigit() and not _pid_alive(int(pid))
    return False


def _is_legacy_temporary(entry_name: str) -> bool:
    """A temporary file of an earlier pus3sp version (``.<output name>.<random>.tmp``, no process id)."""
    return (
        entry_name.startswith(".")
        and entry_name.endswith(".tmp")
        and any(entry_name.startswith(f".{known}.") for known in OUTPUT_NAMES)
    )


class OutputFolder:
    """The staging folder of one run's output set; a context manager.

    ``with OutputFolder(out, known) as stage:`` write every file into ``stage`` (a Path); on a clean
    exit the set replaces ``out`` whole (created with its parents if needed). ``known``: the file
    names the run may write; an existing folder is replaced only if it holds nothing else (or
    carries the marker of an earlier pus3sp run), so a folder of the user's own files is never
    deleted: that is an OutputError before any computation. Names in :data:`OUTPUT_NAMES` count as
    known too.

    Raises:
        OutputError: the folder cannot be created, written or replaced (naming the path).
    """

    def __init__(self, out: str | Path, known: Iterable[str] = ()) -> None:
        self.out = Path(out)
        self.known = set(known) | OUTPUT_NAMES
        self.stage: Path | None = None
        self._created: list[Path] = []

    def __enter__(self) -> Path:
        try:
            return self._enter()
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            raise output_error(self.out, exc, "output folder cannot be written:") from None

    def _enter(self) -> Path:
        out = self.out
        if out.exists() and not out.is_dir():
            raise OutputError(f"output folder {str(out)!r} cannot be written: it is a file")
        if out.is_dir():
            try:
                foreign = sorted(
                    p.name
                    for p in out.iterdir()
                    if (p.name not in self.known or p.is_dir() or p.is_symlink()) and not _is_legacy_temporary(p.name)
                )
            except OSError as exc:
                raise output_error(out, exc, "output folder cannot be read:") from None
            if foreign:
                raise OutputError(
                    f"output folder {str(out)!r} holds entries this run does not write ({', '.join(foreign[:5])}"
                    f"{', ...' if len(foreign) > 5 else ''}): a run replaces its folder as a whole, so choose "
                    "an empty or new folder"
                )
        parent = out.parent if str(out.parent) else Path(".")
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._created = list(reversed(missing))
            remove_stale(parent, out.name)
            # a signal between the folder's creation and its record here would leave it behind: deferred
            with interrupts.deferred():
                self.stage = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}{STAGING_TAG}{os.getpid()}-"))
                os.chmod(self.stage, 0o777 & ~(0o666 ^ _usual_mode()))
        except OSError as exc:
            self._cleanup()
            raise output_error(out, exc, "output folder cannot be written:") from None
        if interrupts.requested():  # a Ctrl-C or SIGTERM while the staging folder was made: none is left
            self._cleanup()
            interrupts.check()
        return self.stage

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        with interrupts.deferred():  # a signal from here on is recorded: the swap and the cleanup run to their end
            if exc_type is not None:
                self._cleanup()
                if isinstance(exc, OSError) and not isinstance(exc, OutputError):
                    raise output_error(self.out, exc) from None
                return
            try:
                self._flush()
                if interrupts.requested():  # a Ctrl-C or SIGTERM before the swap (even one whose exception
                    self._cleanup()  # was swallowed): keep the old set
                    interrupts.check()
                self._commit()
            except OSError as e:
                self._cleanup()
                raise output_error(self.out, e, "cannot replace the output folder") from None
            interrupts.completed(self.out)  # the new set is in place: a later signal cannot undo it

    def _flush(self) -> None:
        """Every staged file on disk with the usual permissions (before the swap: a crash leaves old or new)."""
        assert self.stage is not None
        for f in self.stage.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
            os.chmod(f, _usual_mode())

    def _commit(self) -> None:
        assert self.stage is not None
        stage, out = self.stage, self.out
        if out.is_dir():
            if _exchange(stage, out):  # stage now holds the previous set
                shutil.rmtree(stage, ignore_errors=True)
            else:
                retired = out.parent / f".{out.name}{RETIRED_TAG}{os.getpid()}-{os.urandom(3).hex()}"
                os.rename(out, retired)
                try:
                    os.rename(stage, out)
                except OSError:
                    os.rename(retired, out)  # the previous set back in place, never no set at all
                    raise
                shutil.rmtree(retired, ignore_errors=True)
        else:
            os.rename(stage, out)
        self.stage = None

    def _cleanup(self) -> None:
        if self.stage is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage = None
        for d in reversed(self._created):  # parents this run created, if still empty
            with contextlib.suppress(OSError):
                d.rmdir()
        self._created = []

    def files(self) -> list[Path]:
        """The files of the committed set, as paths in the output folder."""
        return sorted(self.out.iterdir())


def write_files(folder: Path, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write rendered files (text as UTF-8, or bytes) into ``folder`` (a staging folder); returns their paths."""
    paths = []
    for name, content in files.items():
        path = folder / name
        if isinstance(content, str):
            path.write_text(content, encoding="utf-8")
        else:
            path.write_bytes(content)
        paths.append(path)
    return paths


def write_set(out: str | Path, outputs: dict[str, str | bytes]) -> list[Path]:
    """Write already rendered files (text or bytes) as the complete set of ``out`` (see :class:`OutputFolder`)."""
    with OutputFolder(out, outputs) as stage:
        write_files(stage, outputs)
    return [Path(out) / name for name in outputs]
