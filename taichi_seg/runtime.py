"""The one place that initialises Taichi.

``ensure(arch, precision, threads)`` calls ``ti.init`` the first time and again only when the
requested arch, precision or thread count differ from the current ones. A re-initialisation frees
every Taichi field, so objects built before it (a :class:`~taichi_seg.Simulation`) check
:func:`generation` and refuse to run afterwards instead of crashing.

Nothing here runs at import time. ``import taichi`` itself happens lazily inside :func:`ensure`,
so the analysis and rendering code that never needs kernels does not pay for it.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass

from .errors import ConfigError

ARCHES = ("cpu", "cuda", "auto")
CUDA_UNAVAILABLE = "CUDA was requested but Taichi could not start on a GPU here; run on the CPU (arch \"cpu\")"


@dataclass(frozen=True)
class RuntimeConfig:
    arch: str  #: "cpu" or "cuda" (what Taichi actually runs on)
    precision: str  #: "f64" or "f32"
    threads: int | None  #: CPU worker threads (None: Taichi's default)


_current: RuntimeConfig | None = None
_generation = 0


def _taichi():
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import taichi as ti
    return ti


def cuda_available() -> bool:
    """Whether Taichi can start on CUDA here (imports taichi; does not initialise it)."""
    if not _has_nvidia_device():
        return False
    _taichi()
    from taichi._lib import core as _ti_core

    return bool(_ti_core.with_cuda())


def _has_nvidia_device() -> bool:
    return os.path.exists("/dev/nvidiactl") or os.path.exists("/proc/driver/nvidia/version")


def resolve_arch(arch: str) -> str:
    """Map "auto" to "cuda" where a GPU is usable, else "cpu"; validate the name."""
    if arch not in ARCHES:
        raise ConfigError(f"unknown arch '{arch}' (choose from {', '.join(ARCHES)})")
    if arch == "auto":
        return "cuda" if cuda_available() else "cpu"
    return arch


def check_arch(arch: str) -> str:
    """:func:`resolve_arch`, and ConfigError now (before any folder exists) when "cuda" is asked
    for where Taichi has no GPU."""
    arch = resolve_arch(arch)
    if arch == "cuda" and not cuda_available():
        raise ConfigError(CUDA_UNAVAILABLE)
    return arch


def ensure(arch: str = "cpu", precision: str = "f64", threads: int | None = None) -> RuntimeConfig:
    """Initialise Taichi for ``arch`` and ``precision`` unless it already is.

    Args:
        arch: "cpu", "cuda" or "auto".
        precision: "f64" or "f32" (Taichi's default float type).
        threads: CPU threads (None keeps Taichi's default, all cores).

    Returns:
        The configuration in force.

    Raises:
        ConfigError: CUDA was asked for but Taichi could not start on it. Where no GPU is seen at
            all this is known before the runtime in force is touched, so Simulations built on
            it keep working; after a reset they raise "belongs to an earlier Taichi runtime".
    """
    global _current, _generation
    arch = resolve_arch(arch)
    want = RuntimeConfig(arch, precision, threads)
    if _current == want:
        return _current
    if arch == "cuda" and not cuda_available():
        # refuse before ti.reset(): the runtime in force (and every Simulation on it) stays alive
        raise ConfigError(CUDA_UNAVAILABLE)
    ti = _taichi()
    if _current is not None:
        ti.reset()
        # every field of the old runtime is gone from here on, whatever happens next: objects
        # built on it must say so (Simulation._check_alive), not touch freed memory
        _current = None
        _generation += 1
    kwargs = dict(
        arch=ti.cuda if arch == "cuda" else ti.cpu,
        default_fp=ti.f64 if precision == "f64" else ti.f32,
        default_ip=ti.i32,
        log_level=ti.WARN,
        random_seed=0,
        # IEEE arithmetic: with Taichi's default fast-math, LLVM's reassociation and FMA choices
        # depend on how a kernel is laid out, so the same step compiled into the "serial" and the
        # "replicas" kernels gave different last bits (measured; tests/test_engine.py::
        # test_replicas_equal_separate_runs_bitwise). Strict arithmetic cost <= 3 % here.
        fast_math=False,
    )
    if threads is not None and arch == "cpu":
        kwargs["cpu_max_num_threads"] = int(threads)
    with _stdout_to_stderr():  # Taichi prints "[Taichi] Starting on arch=..." on stdout
        ti.init(**kwargs)
    got = ti.lang.impl.current_cfg().arch
    if arch == "cuda" and got != ti.cuda:
        ti.reset()
        _current = None
        _generation += 1
        raise ConfigError(CUDA_UNAVAILABLE)
    _current = want
    _generation += 1
    return _current


@contextlib.contextmanager
def _stdout_to_stderr():
    """Send file descriptor 1 to stderr for a moment, so piped output of our commands stays clean."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def current() -> RuntimeConfig | None:
    """The configuration in force, or None before the first :func:`ensure`."""
    return _current


def generation() -> int:
    """Counts initialisations; a Simulation built under another generation is stale."""
    return _generation


def taichi_version() -> str:
    """Taichi's version string (imports taichi)."""
    return ".".join(str(v) for v in _taichi().__version__)
