"""The run-folder format: its one owner (docs/CONTRACT.md, "Run folders").

A run folder ``recordings/<scenario>[-<variant>]-<UTC %Y%m%dT%H%M%SZ>/`` holds ``manifest.json``,
``timeseries.csv``, ``snapshots.npz``, ``anatomy.npz``, ``checkpoints/`` and, while a process
writes it, ``run.lock``. This module names those files (the constants below; nobody else spells
them), writes them atomically (a temporary name in the same folder, flushed to disk and renamed
over the old file, so a reader or a run killed at any instant sees the old or the new file, never
a half-written one), stamps provenance (:func:`utc_now`, :func:`utc_stamp`, :func:`versions`,
:func:`git_revision`), and reads them back: :class:`RunFolder` (``params()``, ``snapshot_arrays()``,
``read_snapshots()``, ``read_timeseries()`` rows, ``timeseries_table()`` pivoted, ``anatomy()``,
checkpoints) and :func:`load_run`. Everything that writes or reads a run folder (the run driver
:mod:`taichi_seg.run`, the viewer, the renderer, the analysis, export, the sweep and the
synthetic folders of the tests) goes through here.

Each record of a run carries the run's identity (:func:`new_identity`: a run id and a digest of
what decides the physics): the manifest's ``identity``, a last column of ``timeseries.csv``, an
array of ``snapshots.npz`` and ``anatomy.npz``, a key of each checkpoint's meta. The readers refuse
(one line naming the file, and the line) a part of another run.

numpy and the standard library only; importing this does not import Taichi.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import uuid
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from . import __version__, runtime
from .errors import TaichiSegError
from .params import Params, flat_dict, params_from_dict
from .snapshot import DISSIPATION_CHANNELS, Snapshot

MANIFEST = "manifest.json"
TIMESERIES = "timeseries.csv"
SNAPSHOTS = "snapshots.npz"
ANATOMY = "anatomy.npz"
CHECKPOINTS = "checkpoints"
TIMESERIES_COLUMNS = ("time", "replica", "n_left_smooth", "n_left_rough", "kinetic", "elastic", "work_drive",
                      "work_gravity") + tuple(f"diss_{c}" for c in DISSIPATION_CHANNELS)
SNAPSHOT_FIELDS = ("position", "velocity", "angular_velocity", "species", "active", "rolling")
LOCK = "run.lock"
#: The run's identity: the manifest key ``{"run", "digest", "keys"}``, and the array of
#: ``snapshots.npz`` / ``anatomy.npz`` and the checkpoint meta key that carry its token.
IDENTITY = "identity"
#: The last column of ``timeseries.csv``: the run's identity token on every row.
RUN_COLUMN = "run"
#: The header of ``timeseries.csv`` (folders written before run identities lack the last column).
TIMESERIES_HEADER = TIMESERIES_COLUMNS + (RUN_COLUMN,)
#: The manifest keys the identity digest covers: everything that decides the physics and the records.
IDENTITY_KEYS = ("scenario", "variant", "params", "replica_params", "groups", "seeds", "replicas", "n_slots",
                 "seconds", "dt", "plan")
#: The analysis of the folder (``taichi-seg analyze``), beside its figures.
ANALYSIS = "analysis.json"
#: Checkpoints kept in ``checkpoints/`` (the newest ones; older ones are deleted after a write).
KEEP_CHECKPOINTS = 2
_CHECKPOINT_META = ("step", "time", "n_rows", "n_snapshots")


def notice(message: str) -> None:
    """One line on stderr about something a run did on its own (a fallback, a takeover)."""
    print(f"taichi-seg: note: {message}", file=sys.stderr, flush=True)


# ---- atomic files ---------------------------------------------------------------------------------
def _atomic_write(path: Path, write) -> None:
    """Write via ``write(fh)`` to ``path.tmp``, fsync, and rename over ``path``.

    An OSError (a full disk, an I/O error) becomes one TaichiSegError naming ``path``; the old
    file is left as it was.
    """
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise TaichiSegError(f"cannot write {path}: {_os_reason(exc)}") from None
    finally:
        try:
            if tmp.exists():
                tmp.unlink()
        except OSError:
            pass


def _os_reason(exc: OSError) -> str:
    name = errno.errorcode.get(exc.errno or 0)
    return f"{exc.strerror or exc}" + (f" ({name})" if name else "")


def jsonable(x):
    """numpy -> plain Python, NaN/inf -> None, Path -> str (strict JSON for json.dumps)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if np.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    return x


def _digest(value) -> str:
    """16 hex digits of the SHA-256 of ``value`` as canonical JSON (sorted keys, no spaces)."""
    text = json.dumps(jsonable(value), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _key_digests(manifest: Mapping[str, Any]) -> dict[str, str]:
    """The digest of each of the manifest's :data:`IDENTITY_KEYS`."""
    return {k: _digest(manifest.get(k)) for k in IDENTITY_KEYS}


def new_identity(manifest: Mapping[str, Any], adopted: bool = False) -> dict:
    """A new run's identity: a random run id and the digest of the manifest's :data:`IDENTITY_KEYS`
    (``keys``: a digest per key, so that a changed manifest can say which key changed).

    ``adopted``: given to a folder written before run identities; its unmarked parts count as its own.
    """
    keys = _key_digests(manifest)
    identity = {"run": uuid.uuid4().hex[:12], "digest": _digest(keys), "keys": keys}
    if adopted:
        identity["adopted"] = utc_now()
    return identity


def identity_token(identity: Mapping[str, Any]) -> str:
    """``<run id>:<digest>``, the token each record carries."""
    return f"{identity['run']}:{identity['digest']}"


def atomic_write_text(path: Path, text: str) -> None:
    """Replace ``path`` by ``text`` (UTF-8) atomically."""
    _atomic_write(Path(path), lambda fh: fh.write(text.encode("utf-8")))


def write_json(path: Path, data, indent: int = 1) -> None:
    """Replace ``path`` by ``data`` as strict JSON (:func:`jsonable`: numpy to plain Python,
    NaN and inf to null) atomically; the one JSON writer of the records beside the run folders'."""
    atomic_write_text(path, json.dumps(jsonable(data), indent=indent, allow_nan=False) + "\n")


def atomic_savez(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """Replace ``path`` by an uncompressed ``.npz`` of ``arrays`` atomically."""
    _atomic_write(Path(path), lambda fh: np.savez(fh, **arrays))


# ---- provenance -----------------------------------------------------------------------------------
#: Format of the manifest's times (``start_time``, ``heartbeat``, ...) and of the lock's ``since``.
UTC_FORMAT = "%Y-%m-%dT%H:%M:%SZ"
#: Format of the stamp in folder names (``c2-20250101T120000Z``).
STAMP_FORMAT = "%Y%m%dT%H%M%SZ"


def utc_now() -> str:
    """The current UTC time as the manifest records it (``2025-01-01T12:00:00Z``)."""
    return datetime.now(timezone.utc).strftime(UTC_FORMAT)


def utc_stamp() -> str:
    """The current UTC time as folder names carry it (``20250101T120000Z``)."""
    return datetime.now(timezone.utc).strftime(STAMP_FORMAT)


def git_revision() -> str | None:
    """``git describe``-like revision of the package's checkout (``<sha>[+dirty]``), or None."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=5).stdout.strip()
        if not sha:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, str]:
    """Versions of taichi, numpy, python and taichi_seg."""
    try:
        ti_version = runtime.taichi_version()
    except Exception:  # noqa: BLE001 - provenance must not stop a run
        ti_version = "unknown"
    return {"taichi": ti_version, "numpy": np.__version__, "python": platform.python_version(),
            "taichi_seg": __version__}


def replica_diffs(params: Params, replica_params: Sequence[Params] | None, n: int) -> list[dict]:
    """The manifest's ``replica_params``: per replica, the flat keys that differ from ``params``."""
    if not replica_params:
        return [{} for _ in range(n)]
    base = flat_dict(params)
    return [{k: v for k, v in flat_dict(p).items() if base.get(k) != v} for p in replica_params]


def manifest_for(scenario: str, params: Params, *, replicas: int, n_slots: int, seconds: float,
                 **fields) -> dict:
    """A manifest with every key docs/CONTRACT.md promises, for writers other than the run driver
    (the viewer's recordings, synthetic folders); ``fields`` set or replace keys."""
    manifest = {
        "scenario": scenario, "variant": None, "params": params.to_dict(),
        "replica_params": [{} for _ in range(replicas)], "groups": [{} for _ in range(replicas)],
        "seeds": list(range(replicas)), "replicas": replicas, "n_slots": n_slots, "arch": None,
        "precision": params.numerics.precision, "versions": None, "git_revision": None, "start_time": None,
        "end_time": None, "wall_seconds": 0.0, "seconds": seconds, "status": "completed", "reason": None,
        "crest_x": params.crest_x, "box": {"length": params.box.length, "width": params.box.width},
        "command": None,
    }
    manifest.update(fields)
    return manifest


# ---- the lock -------------------------------------------------------------------------------------
def _proc_start(pid: int) -> str | None:
    """Start time of process ``pid`` (Linux /proc, clock ticks), to tell a reused PID apart."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return fh.read().rsplit(b")", 1)[1].split()[19].decode()
    except (OSError, IndexError):
        return None


def _pid_alive(pid: int, start: str | None) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except OSError:
        return False
    return start is None or _proc_start(pid) in (None, start)


def _ago(stamp: str | None) -> str:
    if not stamp:
        return "never"
    try:
        then = datetime.strptime(stamp, UTC_FORMAT).replace(tzinfo=timezone.utc)
    except ValueError:
        return "unknown"
    secs = max(0.0, (datetime.now(timezone.utc) - then).total_seconds())
    if secs < 120:
        return f"{secs:.0f} s ago"
    if secs < 7200:
        return f"{secs / 60:.0f} min ago"
    return f"{secs / 3600:.1f} h ago"


class RunLock:
    """``run.lock`` in a run folder: who writes it (PID, host, since when), held for a session.

    The file is held with ``flock`` for the whole session, so two processes on one machine can
    never both write a folder (a second ``resume`` stops with one line), and the kernel drops the
    lock when its holder dies, however it dies. The file itself stays after a kill -9: it is then
    stale, and the next ``resume`` on the same machine takes it over (with a note). A lock from
    another host cannot be checked from here: ``resume --force`` takes it over.
    """

    def __init__(self, path: Path, fd: int, info: dict):
        self.path, self.fd, self.info = path, fd, info

    @staticmethod
    def read(folder: Path) -> dict | None:
        """The lock's contents (``{"pid", "host", "since", "start"}``), or None when unlocked."""
        try:
            text = (Path(folder) / LOCK).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None
        try:
            info = json.loads(text)
        except ValueError:
            return {}
        return info if isinstance(info, dict) else {}

    @staticmethod
    def state(folder: Path) -> tuple[str, dict | None]:
        """("none" | "running" | "stale" | "elsewhere", lock contents) as seen from here."""
        info = RunLock.read(folder)
        if info is None:
            return "none", None
        pid, host = info.get("pid"), info.get("host")
        if not isinstance(pid, int):
            return "stale", info
        if host != socket.gethostname():
            return "elsewhere", info
        return ("running" if _pid_alive(pid, info.get("start")) else "stale"), info

    @classmethod
    def acquire(cls, folder: Path, force: bool = False) -> "RunLock":
        """Hold ``folder/run.lock`` for this process; TaichiSegError (one line) if another holds it."""
        import fcntl

        folder = Path(folder)
        path = folder / LOCK
        host = socket.gethostname()
        for _ in range(5):
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise TaichiSegError(f"cannot lock {path}: {_os_reason(exc)}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                old = cls.read(folder) or {}
                raise TaichiSegError(
                    f"{folder} is in use: pid {old.get('pid', '?')} on {old.get('host', '?')} holds {LOCK} "
                    f"(since {old.get('since', '?')}); wait for it to end or stop it first") from None
            except OSError:
                pass  # a file system without flock: the PID check below is all there is
            try:
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # released and removed between our open and our flock: try again
                os.close(fd)
                continue
            old = cls.read(folder)
            if old:
                pid = old.get("pid")
                if old.get("host") != host and not force:
                    os.close(fd)
                    raise TaichiSegError(
                        f"{folder} is locked by pid {pid} on host {old.get('host')} (since {old.get('since')}), "
                        f"which cannot be checked from here; if that process is gone: "
                        f"taichi-seg resume --force {folder}")
                if old.get("host") == host and isinstance(pid, int) and pid != os.getpid() \
                        and _pid_alive(pid, old.get("start")) and not force:
                    os.close(fd)  # no flock here, but the PID is alive: refuse rather than race
                    raise TaichiSegError(f"{folder} is in use by pid {pid} (alive); wait for it to end, or "
                                         f"if it is not a taichi-seg run: taichi-seg resume --force {folder}")
                notice(f"taking over the stale lock of {folder} (pid {pid} on {old.get('host')}, since "
                       f"{old.get('since')}: the process is gone)" if old.get("host") == host else
                       f"--force: taking over the lock of {folder} from pid {pid} on {old.get('host')}")
            info = {"pid": os.getpid(), "host": host, "since": utc_now(), "start": _proc_start(os.getpid())}
            data = (json.dumps(info) + "\n").encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, data, 0)
            os.fsync(fd)
            return cls(path, fd, info)
        raise TaichiSegError(f"cannot lock {path}: it keeps changing (another process?)")

    def release(self) -> None:
        """Remove the lock file and let go (at the end of a session, whatever the outcome)."""
        if self.fd is None:
            return
        try:
            if os.stat(self.path).st_ino == os.fstat(self.fd).st_ino:
                os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


# ---- the run folder -------------------------------------------------------------------------------
class RunFolder:
    """One run folder on disk: its manifest and the atomic writers of its records."""

    def __init__(self, path: Path, manifest: dict):
        self.path = Path(path)
        self.manifest = manifest
        self.created = False  #: made by :meth:`create` (not an existing empty folder)
        self.lock: RunLock | None = None

    def acquire(self, force: bool = False) -> None:
        """Hold the folder's :class:`RunLock` (and record it in the manifest) until :meth:`release`."""
        self.lock = RunLock.acquire(self.path, force=force)
        self.manifest["lock"] = {k: self.lock.info[k] for k in ("pid", "host", "since")}

    def release(self) -> None:
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    # identity
    @property
    def identity(self) -> dict | None:
        """The manifest's run identity (:func:`new_identity`), or None for a folder written before
        run identities (or by a writer other than the run driver: the viewer, synthetic folders)."""
        ident = self.manifest.get(IDENTITY)
        return ident if isinstance(ident, dict) and "run" in ident and "digest" in ident else None

    @property
    def token(self) -> str | None:
        """The token this run's records carry (``<run id>:<digest>``), or None without an identity."""
        ident = self.identity
        return identity_token(ident) if ident else None

    def owns(self, token: str | None) -> bool:
        """Whether a part carrying ``token`` (None: no identity) is this run's. A folder without an
        identity owns the unmarked parts; one that adopted an identity on resume owns both."""
        mine = self.token
        if mine is None:
            return token is None
        return token == mine or (token is None and bool(self.identity.get("adopted")))

    def foreign(self, token: str | None) -> str:
        """Why a part carrying ``token`` is not this run's, for a message naming the part."""
        whose = f"run {token}" if token else "no run identity"
        return f"belongs to another run ({whose}; this folder is {'run ' + self.token if self.token else 'unmarked'})"

    def changed_keys(self) -> list[str]:
        """The manifest keys (of :data:`IDENTITY_KEYS`) whose digest no longer matches the recorded
        identity: changed since the run began; [] when they match or the folder has no identity."""
        ident = self.identity
        if ident is None:
            return []
        keys = _key_digests(self.manifest)
        if _digest(keys) == ident["digest"]:
            return []
        recorded = ident.get("keys") if isinstance(ident.get("keys"), dict) else {}
        return [k for k in IDENTITY_KEYS if recorded.get(k) != keys[k]] or [IDENTITY]

    def identity_problem(self) -> str | None:
        """One line saying which manifest keys changed since the run began, or None."""
        changed = self.changed_keys()
        if not changed:
            return None
        return (f"{self.path / MANIFEST}: {', '.join(changed)} changed since the run began (no longer the run's "
                f"identity digest {self.identity['digest']}); put the recorded values back, or start a new run "
                f"with the new ones (taichi-seg run ... --set KEY=VALUE)")

    def _own_arrays(self, path: Path, arrays: dict) -> dict:
        """``arrays`` of an .npz record without its identity; TaichiSegError if it is another run's."""
        token = str(arrays.pop(IDENTITY)) if IDENTITY in arrays else None
        if not self.owns(token):
            raise TaichiSegError(f"{path}: {self.foreign(token)}")
        return arrays

    def remove(self) -> None:
        """Delete what :meth:`create` made (for inputs found bad only once the engine saw them)."""
        self.release()
        if self.created:
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            for child in self.path.iterdir():
                shutil.rmtree(child) if child.is_dir() else child.unlink()

    # construction
    @staticmethod
    def default_path(base: Path, scenario: str, variant: str | None) -> Path:
        """``base/<scenario>[-<variant>]-<UTC timestamp>``, with ``-2``, ``-3``... if taken."""
        stamp = utc_stamp()
        stem = f"{scenario}-{variant}-{stamp}" if variant else f"{scenario}-{stamp}"
        path, k = Path(base) / stem, 2
        while path.exists():
            path, k = Path(base) / f"{stem}-{k}", k + 1
        return path

    @classmethod
    def create(cls, path: Path, manifest: dict) -> "RunFolder":
        """Make the folder (it must not exist, or be empty) and write the manifest.

        Raises TaichiSegError (one line) if the folder cannot be made; leaves nothing behind then.
        """
        path = Path(path)
        for p in (path, *path.parents):
            if p.is_symlink() and not p.exists():
                raise TaichiSegError(f"cannot create run folder {path}: {p} is a symlink that leads nowhere "
                                     f"(a loop, or its target is missing)")
        if path.exists() and not path.is_dir():
            raise TaichiSegError(f"cannot create run folder {path}: it is a file, not a folder")
        if path.exists() and any(path.iterdir()):
            raise TaichiSegError(f"run folder {path} already exists and is not empty")
        made = []
        try:
            for parent in reversed([path, *path.parents]):
                if not parent.exists():
                    parent.mkdir()
                    made.append(parent)
            (path / CHECKPOINTS).mkdir(exist_ok=True)
            folder = cls(path, manifest)
            folder.created = bool(made)
            folder.write_manifest()
        except OSError as exc:
            for p in reversed(made):
                shutil.rmtree(p, ignore_errors=True)
            raise TaichiSegError(f"cannot create run folder {path}: {exc.strerror or exc}") from None
        return folder

    @classmethod
    def open(cls, path: Path, check: bool = True) -> "RunFolder":
        """An existing run folder; TaichiSegError (one line) if ``path`` is not one.

        ``check``: require a taichi-seg run manifest (a dict with "scenario" and "status"); the
        analysis passes False to read partial folders as far as they go.
        """
        path = Path(path)
        mpath = path / MANIFEST
        if not path.is_dir():
            raise TaichiSegError(f"{path} is not a run folder (no such directory)")
        if not mpath.is_file():
            raise TaichiSegError(f"{path} is not a run folder (no {MANIFEST})")
        try:
            manifest = json.loads(mpath.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise TaichiSegError(f"{mpath}: unreadable manifest ({exc})") from None
        if not isinstance(manifest, dict) or (check and ("scenario" not in manifest or "status" not in manifest)):
            raise TaichiSegError(f"{mpath}: not a taichi-seg run manifest")
        return cls(path, manifest)

    # writers
    def write_manifest(self, **changes) -> None:
        self.manifest.update(changes)
        if self.lock is not None:
            self.manifest["heartbeat"] = utc_now()
        atomic_write_text(self.path / MANIFEST, json.dumps(self.manifest, indent=2, allow_nan=False) + "\n")

    def write_timeseries(self, rows: Iterable[Sequence]) -> None:
        """``timeseries.csv`` from rows of :data:`TIMESERIES_COLUMNS`; each row ends with the run's
        identity token (column :data:`RUN_COLUMN`) when the folder has one."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        token = self.token
        w.writerow(TIMESERIES_HEADER if token else TIMESERIES_COLUMNS)
        for row in rows:
            cells = [repr(float(v)) if isinstance(v, float) else v for v in row]
            w.writerow([*cells, token] if token else cells)
        atomic_write_text(self.path / TIMESERIES, buf.getvalue())

    def write_snapshots(self, snaps: Sequence[Mapping[str, np.ndarray]]) -> None:
        """``snapshots.npz`` from entries (dicts of ``time``, ``step`` and :data:`SNAPSHOT_FIELDS`)."""
        if not snaps:
            return
        arrays = {"time": np.array([s["time"] for s in snaps], dtype=np.float64),
                  "step": np.array([s["step"] for s in snaps], dtype=np.int64)}
        for name in SNAPSHOT_FIELDS:
            arrays[name] = np.stack([s[name] for s in snaps])
        self.write_snapshot_arrays(arrays)

    def write_snapshot_arrays(self, arrays: Mapping[str, np.ndarray]) -> None:
        """``snapshots.npz`` from stacked arrays: ``time (S,)``, ``step (S,)`` and
        :data:`SNAPSHOT_FIELDS` (``(S, R, N, ...)``); a missing one is a TaichiSegError."""
        missing = [k for k in ("time", "step", *SNAPSHOT_FIELDS) if k not in arrays]
        if missing:
            raise TaichiSegError(f"{self.path / SNAPSHOTS}: no {', '.join(missing)} to write")
        atomic_savez(self.path / SNAPSHOTS, self._stamped(arrays))

    def write_anatomy(self, record: Mapping[str, np.ndarray]) -> None:
        """``anatomy.npz``: the engine's cumulative escape anatomy (MODEL.md section 13)."""
        atomic_savez(self.path / ANATOMY, self._stamped(record))

    def _stamped(self, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in arrays.items() if k != IDENTITY}
        if self.token:
            out[IDENTITY] = np.asarray(self.token)
        return out

    def checkpoint_folder(self) -> Path:
        """``checkpoints/``, made again when it is missing; TaichiSegError (one line naming it) when
        something else stands in its place."""
        folder = self.path / CHECKPOINTS
        if folder.is_dir():
            return folder
        if folder.exists() or folder.is_symlink():
            raise TaichiSegError(f"{folder}: not a folder (the run keeps its checkpoints there); move it aside")
        try:
            folder.mkdir()
        except OSError as exc:
            raise TaichiSegError(f"cannot make {folder}: {_os_reason(exc)}") from None
        return folder

    def write_checkpoint(self, state: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Path:
        """``checkpoints/ckpt-<step>.npz``: engine state (keys ``state.*``) and JSON ``meta`` (with
        the run's identity token under :data:`IDENTITY`)."""
        arrays = {f"state.{k}": np.asarray(v) for k, v in state.items()}
        arrays["meta"] = np.asarray(json.dumps({**meta, IDENTITY: self.token} if self.token else dict(meta)))
        path = self.checkpoint_folder() / f"ckpt-{int(meta['step']):012d}.npz"
        atomic_savez(path, arrays)
        # only this run's are pruned: a checkpoint of another run (copied in, named as the newest)
        # is not ours to delete, and must not push ours out
        for old in [c for c in self.checkpoints() if self._prunable(c)][:-KEEP_CHECKPOINTS]:
            old.unlink(missing_ok=True)
        return path

    def _prunable(self, path: Path) -> bool:
        """Whether ``path`` is this run's checkpoint, or damaged (whoever wrote it)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
            return self.owns(meta.get(IDENTITY))
        except Exception:  # noqa: BLE001 - unreadable: damaged, as the old rule deleted it
            return True

    # readers
    def checkpoints(self) -> list[Path]:
        folder = self.path / CHECKPOINTS
        return sorted(folder.glob("ckpt-*.npz")) if folder.is_dir() else []

    @staticmethod
    def read_checkpoint(path: Path, required: Sequence[str] = ()) -> tuple[dict, dict]:
        """(engine state, meta) of one checkpoint; TaichiSegError saying what is wrong with it
        (truncated, bit-flipped, empty, an array or a meta key missing)."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                state = {k[6:]: z[k] for k in z.files if k.startswith("state.")}
        except Exception as exc:  # noqa: BLE001 - zip, zlib, npy and JSON errors alike: damaged
            raise TaichiSegError(f"{path.name} is damaged ({type(exc).__name__}: {exc})") from None
        missing = [k for k in _CHECKPOINT_META if not isinstance(meta, dict) or k not in meta]
        missing += [f"state.{k}" for k in required if k not in state]
        if missing:
            raise TaichiSegError(f"{path.name} is incomplete (no {', '.join(missing)})")
        return state, meta

    def latest_checkpoint(self, required: Sequence[str] = ()) -> tuple[dict, dict] | None:
        """(engine state, meta) of the newest readable checkpoint of this run, or None."""
        for path in reversed(self.checkpoints()):
            try:
                state, meta = self.read_checkpoint(path, required)
            except TaichiSegError:
                continue  # unreadable: fall back to the one before
            if self.owns(meta.get(IDENTITY)):
                return state, meta
        return None

    def read_timeseries(self) -> list[list]:
        """Rows of ``timeseries.csv`` (:data:`TIMESERIES_COLUMNS`, without the identity) with numbers
        parsed (replica and counts as int).

        Raises:
            TaichiSegError: the file is not a timeseries, or a row (or the file) is another run's
                (names the file and the line).
        """
        path = self.path / TIMESERIES
        if not path.exists():
            return []
        rows, width = [], len(TIMESERIES_COLUMNS)
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                reader = csv.reader(fh)
                header = tuple(next(reader, None) or ())
                if header not in (TIMESERIES_COLUMNS, TIMESERIES_HEADER):
                    raise TaichiSegError(f"{path}: unexpected header (not a taichi-seg timeseries)")
                marked = header == TIMESERIES_HEADER
                if not marked and not self.owns(None):
                    raise TaichiSegError(f"{path}: {self.foreign(None)}")
                for r in reader:
                    try:
                        if len(r) != len(header):
                            raise ValueError(f"{len(r)} fields, not {len(header)}")
                        rows.append([float(r[0]), int(r[1]), int(r[2]), int(r[3]), *map(float, r[4:width])])
                    except ValueError as exc:
                        raise TaichiSegError(f"{path}: line {reader.line_num}: bad row ({exc})") from None
                    if marked and not self.owns(r[-1]):
                        raise TaichiSegError(f"{path}: line {reader.line_num}: a row that {self.foreign(r[-1])}")
        except UnicodeDecodeError as exc:
            raise TaichiSegError(f"{path}: not text (byte {exc.start} is not UTF-8): damaged?") from None
        except csv.Error as exc:
            raise TaichiSegError(f"{path}: unreadable ({exc})") from None
        except OSError as exc:
            raise TaichiSegError(f"{path}: cannot read: {_os_reason(exc)}") from None
        return rows

    def read_snapshots(self) -> list[dict]:
        """Entries of ``snapshots.npz``; TaichiSegError (naming the file) if it is damaged."""
        path = self.path / SNAPSHOTS
        if not path.exists():
            return []
        arrays = self._own_arrays(path, read_npz(path, ("time", "step", *SNAPSHOT_FIELDS)))
        n = len(arrays["time"])
        if any(len(arrays[k]) != n for k in ("step", *SNAPSHOT_FIELDS)):
            raise TaichiSegError(f"{path}: damaged (arrays of different lengths)")
        return [{"time": float(arrays["time"][i]), "step": int(arrays["step"][i]),
                 **{name: arrays[name][i] for name in SNAPSHOT_FIELDS}} for i in range(n)]

    def params(self) -> tuple[Params, list[Params] | None]:
        """(the manifest's Params, its per-replica Params or None when the replicas share them)."""
        mpath = self.path / MANIFEST
        try:
            params = params_from_dict(self.manifest["params"], str(mpath))
        except (ValueError, KeyError, TypeError) as exc:
            raise TaichiSegError(f"{mpath}: unreadable manifest ({exc})") from None
        replica = [params.with_overrides(d) if d else params for d in self.manifest.get("replica_params") or []]
        return params, replica or None

    def has_snapshots(self) -> bool:
        return (self.path / SNAPSHOTS).is_file()

    def snapshot_arrays(self, require: Sequence[str] = ()) -> dict[str, np.ndarray]:
        """The arrays of ``snapshots.npz`` (``time (S,)``, ``position (S, R, N, 2)`` [m], ...);
        TaichiSegError when there is none yet, it is damaged or lacks an array of ``require``."""
        path = self.path / SNAPSHOTS
        if not path.exists():
            raise TaichiSegError(f"{self.path}: no {SNAPSHOTS} yet (is this a run folder? has it recorded "
                                 f"a snapshot?)")
        return self._own_arrays(path, read_npz(path, require))

    def timeseries_table(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``timeseries.csv`` pivoted on (time, replica): ((T,) times [s], {column: (R, T) float}),
        NaN where a replica has no row at a time. Needs the columns time, replica and the two
        counts; TaichiSegError (naming the file) when it is missing or damaged."""
        path = self.path / TIMESERIES
        if not path.exists():
            raise TaichiSegError(f"{self.path}: {TIMESERIES} missing")
        try:
            with open(path, newline="", encoding="utf-8") as fh:
                reader = csv.reader(fh)
                try:
                    header = next(reader)
                except StopIteration:
                    raise TaichiSegError(f"{path}: empty file") from None
                rows = [r for r in reader if r]
        except UnicodeDecodeError as exc:
            raise TaichiSegError(f"{path}: not text (byte {exc.start} is not UTF-8): damaged?") from None
        except csv.Error as exc:
            raise TaichiSegError(f"{path}: unreadable ({exc})") from None
        for col in ("time", "replica", "n_left_smooth", "n_left_rough"):
            if col not in header:
                raise TaichiSegError(f"{path}: column {col!r} missing (have {', '.join(header)[:200]})")
        if not rows:
            raise TaichiSegError(f"{path}: no data rows")
        for k, r in enumerate(rows):
            if len(r) != len(header):
                raise TaichiSegError(f"{path}: data row {k + 1} has {len(r)} fields, the header {len(header)}")
        if RUN_COLUMN in header:  # the identity column: every row must be this run's
            j = header.index(RUN_COLUMN)
            for k, r in enumerate(rows):
                if not self.owns(r[j]):
                    raise TaichiSegError(f"{path}: data row {k + 1} {self.foreign(r[j])}")
            header = header[:j] + header[j + 1:]
            rows = [r[:j] + r[j + 1:] for r in rows]
        elif not self.owns(None):
            raise TaichiSegError(f"{path}: {self.foreign(None)}")
        try:
            data = np.array(rows, dtype=float)
        except ValueError as exc:
            raise TaichiSegError(f"{path}: a value is not a number ({exc})") from None
        t_col, r_col = header.index("time"), header.index("replica")
        if not np.all(np.isfinite(data[:, [t_col, r_col]])) or np.any(data[:, r_col] < 0):
            raise TaichiSegError(f"{path}: a time or replica is not a finite number >= 0")
        times = np.unique(data[:, t_col])
        reps = data[:, r_col].astype(int)
        ti = np.searchsorted(times, data[:, t_col])
        series = {}
        for j, name in enumerate(header):
            if name in ("time", "replica"):
                continue
            arr = np.full((int(reps.max()) + 1, len(times)), np.nan)
            arr[reps, ti] = data[:, j]
            series[name] = arr
        return times, series

    def anatomy(self) -> dict[str, np.ndarray] | None:
        """``anatomy.npz`` (the engine's escape anatomy, MODEL.md §13) as a dict, or None."""
        path = self.path / ANATOMY
        return self._own_arrays(path, read_npz(path)) if path.exists() else None


def read_npz(path: Path, require: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file; TaichiSegError naming the file when it is damaged
    (truncated, bit-flipped, empty, not a zip) or lacks an array of ``require``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - zip, zlib and npy errors alike: the file is damaged
        raise TaichiSegError(f"{path}: unreadable, damaged? ({type(exc).__name__}: {exc})") from None
    for key in require:
        if key not in arrays:
            raise TaichiSegError(f"{path}: missing array '{key}'")
    return arrays


# ---- what is recorded ----------------------------------------------------------------------------
def load_run(run_dir, require: Sequence[str] = ("time", "position", "species")):
    """(params, replica_params or None, snapshots.npz arrays) of a run folder (docs/CONTRACT.md).

    ``require``: the arrays of ``snapshots.npz`` the caller needs (one-line error if absent)."""
    folder = RunFolder.open(Path(run_dir), check=False)
    if not folder.has_snapshots():
        folder.snapshot_arrays()  # the one-line "no snapshots yet" before any manifest error
    params, replica_params = folder.params()
    return params, replica_params, folder.snapshot_arrays(require)


def timeseries_rows(snap: Snapshot, crest_x: float) -> list[list]:
    """One row per replica of :data:`TIMESERIES_COLUMNS` from a snapshot (SI units)."""
    counts = snap.count_left_of(crest_x)
    rows = []
    for r in range(snap.n_replicas):
        rows.append([float(snap.time), r, int(counts[r, 0]), int(counts[r, 1]), float(snap.kinetic[r]),
                     float(snap.elastic[r]), float(snap.work_drive[r]), float(snap.work_gravity[r]),
                     *(float(snap.dissipation[c][r]) for c in DISSIPATION_CHANNELS)])
    return rows


def snapshot_record(snap: Snapshot) -> dict:
    """The fields of one entry of ``snapshots.npz``."""
    return {"time": float(snap.time), "step": int(snap.step), "position": snap.position,
            "velocity": snap.velocity, "angular_velocity": snap.angular_velocity,
            "species": snap.species.astype(np.int8), "active": snap.active.astype(bool),
            "rolling": snap.rolling.astype(bool)}

