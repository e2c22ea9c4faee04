"""The shared-memory pool under a memlock limit, as in any container or for a non-root user.

Zenoh locks its pools in RAM; without CAP_IPC_LOCK a 32 MiB pool cannot be made under Docker's
default 8 MiB limit. The pool is then fitted under the limit instead of giving up shared memory.
The child process drops CAP_IPC_LOCK (util-linux ``setpriv``) and lowers its own limit.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

CHILD = """
import logging, resource, sys
logging.basicConfig(level=logging.WARNING)
resource.setrlimit(resource.RLIMIT_MEMLOCK, (int(sys.argv[1]), int(sys.argv[1])))
import zenoh
from shared.shmpool import ShmPayloads
pool = ShmPayloads(True)
pool.prepare()
frame = bytes(640 * 480 * 5 + 256)        # an RGB-D VGA frame and its header
print(type(pool.wrap(frame)).__name__, pool._pool_bytes)
"""


def _without_ipc_lock(limit: int) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["setpriv", "--inh-caps=-ipc_lock", "--bounding-set=-ipc_lock", sys.executable, "-c",
                           CHILD, str(limit)], capture_output=True, text=True, timeout=60)


@pytest.mark.skipif(shutil.which("setpriv") is None or os.geteuid() != 0,
                    reason="needs util-linux setpriv and root to drop CAP_IPC_LOCK")
def test_the_pool_is_fitted_under_an_8_mib_memlock_limit() -> None:
    done = _without_ipc_lock(8 << 20)
    assert done.returncode == 0, done.stderr
    kind, size = done.stdout.split()
    assert kind == "ZBytes" and int(size) == 6 << 20, done.stdout
    assert "pool of 6.0 MiB, not 32" in done.stderr


@pytest.mark.skipif(shutil.which("setpriv") is None or os.geteuid() != 0,
                    reason="needs util-linux setpriv and root to drop CAP_IPC_LOCK")
def test_under_a_tiny_limit_frames_go_as_bytes() -> None:
    done = _without_ipc_lock(64 << 10)       # Docker's old default: 64 KiB
    assert done.returncode == 0, done.stderr
    assert done.stdout.split()[0] == "bytes", done.stdout
    assert "sending them as bytes" in done.stderr
