"""What every external DEM engine (a binary run as a subprocess) shares: finding the binary,
refusing clearly when it is missing, and reporting its version for the provenance."""

from __future__ import annotations

import re
import shutil
import subprocess


class ExternalEngine:
    """Base of `engine_yade.YadeEngine` and `harness.dem_lammps.engine.LammpsEngine`.

    Subclasses set ``name``, ``install_hint``, ``executable`` (in ``__init__``), the arguments
    that make the binary print its version (``version_args``) and a regex whose first group is
    the version (``version_pattern``).
    """

    name = "engine"
    install_hint = "the DEM engine is not installed"
    version_args: tuple[str, ...] = ("--version",)
    version_pattern = r"(\S+)"
    executable = ""
    _version_cache: dict = {}

    def path(self) -> str | None:
        return shutil.which(self.executable)

    def available(self) -> bool:
        return self.path() is not None

    def require(self) -> str:
        p = self.path()
        if p is None:
            raise FileNotFoundError(self.install_hint)
        return p

    def version(self) -> str:
        """The binary's version string (cached per path)."""
        p = self.require()
        if p not in self._version_cache:
            try:
                out = subprocess.run([p, *self.version_args], capture_output=True, text=True, timeout=60).stdout
                m = re.search(self.version_pattern, out)
                self._version_cache[p] = m.group(1) if m else out.strip().splitlines()[0]
            except Exception as exc:  # noqa: BLE001 - a version probe must not sink a run
                self._version_cache[p] = f"unknown ({exc})"
        return self._version_cache[p]
