"""A Docker engine and the clients to drive it, on a machine with Docker or only Debian's packages.

Used by ``deploy.docker_test`` (``./run docker-test``):

* the engine: the one ``docker info`` reaches (``DOCKER_HOST`` or the default socket), else a
  private ``dockerd`` started here as root with its own data root, exec root and socket under a
  temporary folder (Debian's ``docker.io`` and ``docker-compose`` are installed with apt first
  when missing); it is stopped and its folder removed at the end;
* the clients: a ``docker`` CLI that can build with BuildKit (for the Dockerfile's build secret)
  and Compose (``docker compose`` v2 or Debian's ``docker-compose`` 1.29);
* the base image: ``python:3.11-slim`` when it is present or can be pulled, else Debian 12 built
  locally with ``debootstrap --variant=minbase`` and ``docker import`` (Python 3.11 with a venv's
  ``python`` first on PATH), its root file system cached as a tar between runs.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

LOG = logging.getLogger("docker-test")

OFFICIAL_BASE = "python:3.11-slim"
LOCAL_BASE = "humanfollow-base:bookworm"
APT_PACKAGES = ("docker.io", "docker-compose")
BASE_PACKAGES = ("python3", "python3-venv", "ca-certificates")
BASE_VENV = "/opt/venv"
BASE_CHANGES = (f"ENV PATH={BASE_VENV}/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
                "ENV LANG=C.UTF-8", 'CMD ["python"]')
"""The local base: Debian 12's python3 (3.11) as ``python`` with its pip, like the official image."""


class EngineSettings(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    cache_dir: Path = Field(description="where the local base image's root file system is kept between runs")
    base: str = Field(description="'auto' (official image if it can be had, else local), or an image name")
    install: bool = Field(description="install Debian's docker.io/docker-compose/debootstrap with apt if missing")


def run(command: Sequence[str], *, env: dict[str, str] | None = None, check: bool = True, timeout: float | None = None,
        capture: bool = True, stdin: int | None = None) -> subprocess.CompletedProcess[str]:
    LOG.debug("$ %s", " ".join(command))
    return subprocess.run(list(command), env=env, check=check, timeout=timeout, text=True, stdin=stdin,
                          stdout=subprocess.PIPE if capture else None, stderr=subprocess.STDOUT if capture else None)


def apt_install(packages: Sequence[str]) -> None:
    if os.geteuid() != 0:
        raise SystemExit(f"docker-test: {' '.join(packages)} missing and not root to install them with apt")
    LOG.info("installing %s with apt", " ".join(packages))
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    run(["apt-get", "update", "-qq"], env=env)
    run(["apt-get", "install", "-y", "-qq", "--no-install-recommends", *packages], env=env)


class Engine:
    """The engine and its clients; ``close()`` stops a dockerd started here and removes its folder."""

    def __init__(self, settings: EngineSettings) -> None:
        self.settings = settings
        self.env = dict(os.environ)
        self._dockerd: subprocess.Popen[bytes] | None = None
        self._folder: Path | None = None
        self._created_bridge = False
        present = shutil.which("docker")
        if not (present and self._reachable_with(present)):
            missing = [package for package, tool in zip(APT_PACKAGES, ("dockerd", "docker-compose"))
                       if not shutil.which(tool)]
            if missing and settings.install:
                apt_install(missing)
        self.docker = self._docker_cli()
        if not self._reachable():
            self._start_private_dockerd()
        self.compose = self._compose_cli()

    # --- clients ----------------------------------------------------------------------------
    def _docker_cli(self) -> str:
        candidates = [c for c in (shutil.which("docker"), "/usr/bin/docker") if c and Path(c).exists()]
        for candidate in dict.fromkeys(candidates):
            if self._builds_with_buildkit(candidate):
                return candidate
        raise SystemExit(f"docker-test: no docker CLI that builds with BuildKit among {candidates}")

    @staticmethod
    def _builds_with_buildkit(cli: str) -> bool:
        """CLIs before 23 build with DOCKER_BUILDKIT=1 themselves; later ones need the buildx plugin."""
        if run([cli, "buildx", "version"], check=False).returncode == 0:
            return True
        version = run([cli, "version", "--format", "{{.Client.Version}}"], check=False).stdout.strip()
        major = version.split(".")[0]
        return major.isdigit() and int(major) < 23

    def _compose_cli(self) -> list[str]:
        if run([self.docker, "compose", "version"], env=self.env, check=False).returncode == 0:
            return [self.docker, "compose"]
        if shutil.which("docker-compose"):
            return ["docker-compose"]
        raise SystemExit("docker-test: neither `docker compose` nor `docker-compose` found")

    # --- the engine -------------------------------------------------------------------------
    def _reachable_with(self, cli: str) -> bool:
        return run([cli, "info", "--format", "{{.ServerVersion}}"], env=self.env, check=False,
                   timeout=30).returncode == 0

    def _reachable(self) -> bool:
        return self._reachable_with(self.docker)

    def _start_private_dockerd(self) -> None:
        if not shutil.which("dockerd"):
            raise SystemExit("docker-test: no Docker engine reachable and no dockerd to start")
        if os.geteuid() != 0:
            raise SystemExit("docker-test: no Docker engine reachable; starting a private dockerd needs root")
        self._created_bridge = not Path("/sys/class/net/docker0").exists()
        self._folder = Path(tempfile.mkdtemp(prefix="hf-dockerd-"))
        socket = self._folder / "docker.sock"
        log = (self._folder / "dockerd.log").open("wb")
        self._dockerd = subprocess.Popen(
            ["dockerd", "--data-root", str(self._folder / "data"), "--exec-root", str(self._folder / "exec"),
             "--pidfile", str(self._folder / "dockerd.pid"), "--host", f"unix://{socket}"],
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.env["DOCKER_HOST"] = f"unix://{socket}"
        deadline = time.monotonic() + 60
        while not self._reachable():
            if self._dockerd.poll() is not None or time.monotonic() > deadline:
                tail = (self._folder / "dockerd.log").read_text(errors="replace")[-2000:]
                self.close()
                raise SystemExit(f"docker-test: the private dockerd did not come up:\n{tail}")
            time.sleep(0.5)
        LOG.info("private dockerd (pid %d) on %s", self._dockerd.pid, socket)

    def close(self) -> None:
        if self._dockerd is not None:
            self._dockerd.terminate()
            try:
                self._dockerd.wait(60)
            except subprocess.TimeoutExpired:
                self._dockerd.kill()
                self._dockerd.wait()
            LOG.info("private dockerd stopped")
            self._dockerd = None
            if self._created_bridge and Path("/sys/class/net/docker0").exists():
                run(["ip", "link", "delete", "docker0"], check=False)
        if self._folder is not None:
            for _ in range(30):   # containerd and its shims may still hold mounts for a moment
                shutil.rmtree(self._folder, ignore_errors=True)
                if not self._folder.exists():
                    break
                time.sleep(1.0)
            else:
                LOG.warning("could not remove %s", self._folder)
            self._folder = None

    # --- images -----------------------------------------------------------------------------
    def has_image(self, image: str) -> bool:
        return run([self.docker, "image", "inspect", image], env=self.env, check=False).returncode == 0

    def base_image(self) -> str:
        """The image the Dockerfile builds from (its BASE argument)."""
        if self.settings.base != "auto":
            return self.settings.base
        if self.has_image(OFFICIAL_BASE):
            return OFFICIAL_BASE
        if self.has_image(LOCAL_BASE):   # imported earlier: a new import would void the build cache
            return LOCAL_BASE
        pulled = run([self.docker, "pull", OFFICIAL_BASE], env=self.env, check=False, timeout=300)
        if pulled.returncode == 0:
            return OFFICIAL_BASE
        LOG.info("cannot pull %s (%s): building the local base %s", OFFICIAL_BASE,
                 pulled.stdout.strip().splitlines()[-1:], LOCAL_BASE)
        self._import_local_base()
        return LOCAL_BASE

    def _import_local_base(self) -> None:
        recipe = "\n".join(("bookworm minbase", *BASE_PACKAGES, BASE_VENV)).encode()
        rootfs = self.settings.cache_dir / f"base-bookworm-{hashlib.sha256(recipe).hexdigest()[:12]}.tar"
        if not rootfs.exists():
            self._debootstrap(rootfs)
        else:
            LOG.info("local base from the cache %s", rootfs)
        with rootfs.open("rb") as tar:
            changes = [arg for change in BASE_CHANGES for arg in ("--change", change)]
            run([self.docker, "import", *changes, "-", LOCAL_BASE], env=self.env, stdin=tar.fileno())

    def _debootstrap(self, rootfs: Path) -> None:
        if not shutil.which("debootstrap"):
            apt_install(["debootstrap"])
        started = time.monotonic()
        with tempfile.TemporaryDirectory(prefix="hf-debootstrap-") as folder:
            root = Path(folder) / "root"
            LOG.info("debootstrap --variant=minbase bookworm (a few minutes, once: cached in %s)", rootfs.parent)
            run(["debootstrap", "--variant=minbase", f"--include={','.join(BASE_PACKAGES)}", "bookworm", str(root),
                 "http://deb.debian.org/debian"], timeout=1800)
            run(["chroot", str(root), "python3", "-m", "venv", BASE_VENV])
            for leftovers in ("var/cache/apt/archives", "var/lib/apt/lists"):
                for item in (root / leftovers).glob("*"):
                    if item.is_file():
                        item.unlink()
            rootfs.parent.mkdir(parents=True, exist_ok=True)
            partial = rootfs.with_suffix(".partial")
            run(["tar", "-C", str(root), "-cf", str(partial), "."])
            partial.rename(rootfs)
        LOG.info("local base root file system built in %.0f s", time.monotonic() - started)

    def build(self, image: str, base: str, extras: str = "", pip_cert: Path | None = None) -> float:
        """``docker build`` of deploy/Dockerfile; returns the wall time in seconds."""
        command = [self.docker, "build", "-f", "deploy/Dockerfile", "--build-arg", f"BASE={base}",
                   "--build-arg", f"EXTRAS={extras}", "-t", image]
        if pip_cert is not None:
            command += ["--secret", f"id=pip_cert,src={pip_cert}"]
        started = time.monotonic()
        built = run([*command, "."], env=dict(self.env, DOCKER_BUILDKIT="1"), check=False, timeout=3600)
        if built.returncode != 0:
            raise SystemExit(f"docker-test: building {image} failed:\n{built.stdout[-4000:]}")
        return time.monotonic() - started

    def image_size_mb(self, image: str) -> float:
        size = run([self.docker, "image", "inspect", "--format", "{{.Size}}", image], env=self.env).stdout
        return int(size.strip()) / 1e6
