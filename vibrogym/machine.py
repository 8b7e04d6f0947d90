"""What this process computes on: CPU model, the BLAS library numpy calls and the kernel
it chose, library versions.

Recorded with every stored result (:mod:`vibrogym.evaluation.provenance`) and every saved
agent (``agent.json["machine"]``), so that a float that differs in its last bits on another
machine names its cause: OpenBLAS picks its kernels at run time by CPU (``Haswell``,
``SkylakeX`` ...), and a block product summed in another order rounds differently. The
BLAS entries come from :func:`threadpoolctl.threadpool_info` (the loaded libraries, not the
build configuration).
"""

from __future__ import annotations

import platform
import socket
from pathlib import Path

__all__ = ["blas", "cpu_model", "describe"]


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas() -> list[dict]:
    """The BLAS libraries loaded in this process: implementation, version, kernel
    (``architecture``) and threads; empty where threadpoolctl cannot tell."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # a dependency, but a broken install should not stop a bench
        return []
    keys = ("internal_api", "version", "architecture", "num_threads")
    return [
        {k: info.get(k) for k in keys}
        for info in threadpool_info()
        if info.get("user_api") == "blas"
    ]


def describe(host: bool = True) -> dict:
    """CPU, BLAS, platform and versions (and the host name unless ``host=False``: saved
    agents are shared, their machine's name is not needed to explain a rounding)."""
    import numpy as np

    import vibrogym

    out = {
        "cpu": cpu_model(),
        "blas": blas(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "vibrogym": vibrogym.__version__,
    }
    if host:
        out["host"] = socket.gethostname()
    return out
