"""The LAMMPS engine (`harness.dem.engine.Engine`), run by ``lmp``.

Units d = rho_p = g = 1. The lifecycle (`harness.dem.run`) drives it with the same control
dict as the YADE engine and gets the same outputs: the energy CSV (t, KE, h, u_mean, steps), the
status JSON, snapshots ``snap_%06d.npz`` and the checkpoint.

Checkpoint (``*.lmp.tar``): an uncompressed tar of the LAMMPS restart file (atoms, shear history
of pair and walls) and ``clock.json`` (t, step, dt). The clock is needed because this LAMMPS
version resets ``time`` to 0 at the first run after ``read_restart``.

Serial: ``lmp -in ...``; ``ranks`` > 1: ``mpirun -np N lmp -in ...`` (``--allow-run-as-root`` when
running as root). ``EKT_LAMMPS`` overrides the executable.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import subprocess
import tarfile
from pathlib import Path
from typing import Callable

import numpy as np

from continuum.fileio import atomic_write_bytes, atomic_write_json, atomic_write_text
from harness.scenarios import Scenario

from ..engine import ExternalEngine, SegmentResult, exit_text, log_size, progressed, run_streaming, segment_output
from . import dump, inputs

INSTALL_HINT = (
    "lmp (LAMMPS) is not on PATH: install it with `sudo apt-get install -y lammps` (Debian/Ubuntu; "
    "only needed for --engine lammps), or set EKT_LAMMPS=/path/to/lmp"
)
SCENE_SIDECAR = "lammps_scene.json"
DATA_FILE = "init.data"
#: Per-segment LAMMPS work folder (input, log, dumps, restart) under the run directory; removed
#: after a successful segment, kept after a failure for inspection.
WORK_DIR = "lammps_work"


def _atomic_json(path: Path, obj: dict) -> None:
    atomic_write_json(Path(path), obj, indent=1)


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def write_checkpoint(path: Path, restart: Path, clock: dict) -> None:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(restart, arcname="state.restart")
        info = tarfile.TarInfo("clock.json")
        raw = json.dumps(clock).encode()
        info.size = len(raw)
        tar.addfile(info, io.BytesIO(raw))
    atomic_write_bytes(Path(path), buf.getvalue())


def read_checkpoint(path: Path, into: Path) -> tuple[Path, dict]:
    """Unpack a checkpoint into ``into``: (restart file, clock dict)."""
    try:
        with tarfile.open(path, mode="r") as tar:
            tar.extract("state.restart", into)
            clock = json.loads(tar.extractfile("clock.json").read())  # type: ignore[union-attr]
    except (tarfile.TarError, KeyError, OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a LAMMPS checkpoint of this harness ({exc})") from None
    return into / "state.restart", clock


#: The LAMMPS input that dumps the atoms of a restart file (sorted by id; ids 1..n_base are the
#: glued base, then the flowing spheres, as `inputs.initial_state` numbers them).
RESTART_DUMP_INPUT = "read_restart {restart}\nwrite_dump all custom {dump} {columns} modify sort id format float %.10g\n"
#: Columns of a state export (the `harness.snapshot` particle keys).
STATE_COLUMNS = ("id", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz")


def restart_atoms(exe: str, restart: Path, workdir: Path, columns=("id", "type", "z")) -> dict[str, np.ndarray]:
    """Columns of every atom (snapshot frame, floor top at 0) of a LAMMPS restart file, by id."""
    workdir.mkdir(parents=True, exist_ok=True)
    inp, out = workdir / "in.restart_dump", workdir / "restart.dump"
    out.unlink(missing_ok=True)
    inp.write_text(RESTART_DUMP_INPUT.format(restart=Path(restart).resolve(), dump=out.resolve(),
                                             columns=" ".join(columns)))
    subprocess.run([exe, "-in", str(inp), "-log", "none", "-nocite"], cwd=workdir, capture_output=True,
                   timeout=600, check=False)
    if not out.exists():
        raise ValueError(f"{restart}: LAMMPS could not read it back")
    _, _, cols, data = dump.read_dump(out)
    out.unlink()
    return {c: data[:, cols.index(c)] for c in columns}


def restart_heights(exe: str, restart: Path, workdir: Path) -> np.ndarray:
    """Heights z of the flowing spheres in a LAMMPS restart file."""
    a = restart_atoms(exe, restart, workdir)
    return a["z"][a["type"] == inputs.FLOWING_TYPE]


class LammpsEngine(ExternalEngine):
    name = "lammps"
    checkpoint_suffix = ".lmp.tar"
    script_name = "scene.lmp"

    install_hint = INSTALL_HINT
    imports_state = True  # the ``import`` action: a data file written from the state (`inputs.state_from_npz`)
    version_args = ("-h",)
    version_pattern = r" - (\d+ \w+ \d{4}(?: - Update \d+)?)"

    def __init__(self, executable: str | None = None, ranks: int = 1):
        if int(ranks) < 1:
            raise ValueError(f"ranks must be >= 1; got {ranks!r}")
        self.executable = executable or os.environ.get("EKT_LAMMPS") or "lmp"
        self.ranks = int(ranks)
        self.threads = self.ranks  # what the lifecycle records as engine_threads

    # ---------------------------------------------------------------- discovery
    def available(self) -> bool:
        return self.path() is not None and (self.ranks == 1 or shutil.which("mpirun") is not None)


    def command(self, input_path: Path, log: Path) -> list[str]:
        base = [self.require(), "-in", str(input_path), "-log", str(log), "-nocite"]
        if self.ranks == 1:
            return base
        mpi = ["mpirun", "-np", str(self.ranks)]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            mpi.append("--allow-run-as-root")
        return mpi + base

    # ---------------------------------------------------------------- inputs
    def write_script(self, path: Path, scenario, fidelity_name: str, contact) -> str:
        """Write the documented scene (``path``), the initial configuration (``init.data``) and
        the sidecar the segments are generated from; return the sha256 of scene + data."""
        path = Path(path)
        lc = inputs.LammpsContact.from_yade(contact)
        text = inputs.scene_text(scenario, fidelity_name, contact, lc)
        data = inputs.data_file(scenario)
        atomic_write_text(path, text)
        atomic_write_text(path.parent / DATA_FILE, data)
        _atomic_json(path.parent / SCENE_SIDECAR, {"scenario": scenario.to_dict(), "fidelity": fidelity_name,
                                                   "lammps_contact": lc.to_dict(), "contact": contact.to_dict()})
        return hashlib.sha256(text.encode() + data.encode()).hexdigest()

    def write_inputs(self, scenario, fidelity_name: str, contact, run_dir: Path) -> Path:
        """Convenience: `write_script` into ``run_dir/scene.lmp``; returns its path."""
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        p = run_dir / self.script_name
        self.write_script(p, scenario, fidelity_name, contact)
        return p

    @staticmethod
    def _scene(script: Path):
        side = json.loads((Path(script).parent / SCENE_SIDECAR).read_text())
        sc = Scenario(**side["scenario"])
        return sc, inputs.LammpsContact(**side["lammps_contact"]), side

    def export_state(self, checkpoint: Path, out: Path, workdir: Path) -> dict:
        """Write the particles of a checkpoint to ``out`` (``.npz``: ``pos``, ``vel``, ``omega``,
        ``fixed``, base first then flowing, each in id order; snapshot frame) for another engine
        to start from; returns the clock (``t``, ``step``). Contacts' shear history is not carried."""
        restart, clock = read_checkpoint(Path(checkpoint), Path(workdir))
        a = restart_atoms(self.require(), restart, Path(workdir), STATE_COLUMNS)
        fixed = a["type"] != inputs.FLOWING_TYPE
        order = np.lexsort((a["id"], ~fixed))  # base first, each group by id
        atomic_write_bytes(Path(out), _npz(pos=np.stack([a["x"], a["y"], a["z"]], 1)[order],
                                           vel=np.stack([a["vx"], a["vy"], a["vz"]], 1)[order],
                                           omega=np.stack([a["omegax"], a["omegay"], a["omegaz"]], 1)[order],
                                           fixed=fixed[order], time=np.float64(clock["t"]),
                                           step=np.int64(clock["step"])))
        return {"t": float(clock["t"]), "step": int(clock["step"])}

    def checkpoint_heights(self, checkpoint: Path, workdir: Path) -> tuple[float, np.ndarray]:
        """(t, heights of the flowing spheres) of one of this engine's checkpoints (post-hoc analysis)."""
        restart, clock = read_checkpoint(Path(checkpoint), Path(workdir))
        return float(clock["t"]), restart_heights(self.require(), restart, Path(workdir))

    # ---------------------------------------------------------------- one segment
    def run_segment(self, script: Path, control: dict, workdir: Path, log_path: Path,
                    timeout_s: float | None = None,
                    on_progress: Callable[[dict], None] | None = None) -> SegmentResult:
        """Run one segment; never raises for a failed simulation (the failure is classified)."""
        self.require()
        # Absolute paths: LAMMPS runs in the segment folder, the input names files elsewhere.
        script, workdir = Path(script).resolve(), Path(workdir).resolve()
        sc, lc, side = self._scene(script)
        name = str(control.get("segment", "segment"))
        # outside segments/: the lifecycle rolls that folder back file by file
        seg = workdir / WORK_DIR / name
        shutil.rmtree(seg, ignore_errors=True)
        (seg / "dumps").mkdir(parents=True)
        status_path = Path(control["status_json"])
        status_path.unlink(missing_ok=True)
        t0, step0 = 0.0, 0
        data_path = Path(script).parent / DATA_FILE
        if control["action"] == "import":
            try:
                state = inputs.state_from_npz(control["state"], sc)
            except (OSError, KeyError, ValueError) as exc:
                return SegmentResult(False, "crash", f"cannot import the state {control['state']}: {exc}")
            data_path = seg / "import.data"
            data_path.write_text(inputs.data_file(sc, state))
            t0, step0 = float(control.get("state_t", 0.0)), int(control.get("state_iter", 0))
        elif control["action"] != "build":
            try:
                restart, clock = read_checkpoint(Path(control["load"]), seg)
            except ValueError as exc:
                return SegmentResult(False, "missing_output", str(exc))
            t0, step0 = float(clock["t"]), int(clock["step"])
            control = dict(control, load=str(restart))
        paths = {"data": str(data_path), "energy_csv": str(seg / "energy.raw.csv"),
                 "restart_out": str(seg / "out.restart"), "end_json": str(seg / "end.json"),
                 "dump_dir": str(seg / "dumps")}
        if control.get("end_z"):
            paths["end_dump"] = str(seg / "end_z.dump")
        inp = seg / "in.segment"
        inp.write_text(inputs.segment_input(sc, lc, control, paths, t0=t0, step0=step0))
        cmd = self.command(inp, seg / "lammps.log")
        offset = log_size(log_path)
        rc, wall, timed_out = run_streaming(cmd, seg, log_path, name, timeout_s, on_progress, own_session=True)
        if timed_out:
            return SegmentResult(False, "timeout", f"LAMMPS segment killed after the {timeout_s:g} s timeout",
                                 returncode=rc, wall_s=wall)
        end_p = seg / "end.json"
        end = json.loads(end_p.read_text()) if end_p.exists() else {}
        if end.get("n_escaped", 0) > 0:
            st = dict(ok=False, failure="escape", t=end["t"], iter=end["iter"], n_escaped=int(end["n_escaped"]),
                      message=f"{int(end['n_escaped'])} flowing spheres left the domain by t={end['t']:.3f}")
            _atomic_json(status_path, st)
            return SegmentResult(False, "escape", st["message"], st, rc, wall)
        if rc != 0:
            out = segment_output(log_path, offset)
            err = _errors(seg / "lammps.log", out)
            if err:  # LAMMPS's own ERROR line: an input error, never retried
                return SegmentResult(False, "crash", f"LAMMPS exited ({exit_text(rc)}): {err}", {}, rc, wall)
            if not (_stepped(Path(paths["energy_csv"]), step0) or progressed(out)):
                return SegmentResult(False, "startup", f"LAMMPS did not start ({exit_text(rc)}, no ERROR line, no "
                                     f"step made): {' | '.join(out[-3:])}", {}, rc, wall)
            # it ran and died mid-way (e.g. killed): a failure of this segment, not of its start
            return SegmentResult(False, "crash", f"LAMMPS segment died mid-way ({exit_text(rc)}): "
                                 f"{' | '.join(out[-3:])}", {}, rc, wall)
        if not end or not Path(paths["restart_out"]).exists():
            return SegmentResult(False, "missing_output", "LAMMPS ended without its end state or restart file",
                                 {}, rc, wall)
        _write_energy(Path(paths["energy_csv"]), Path(control["energy_csv"]), step0)
        written: list[str] = []
        idx = int(control.get("snapshot_index", 0))
        if control.get("snapshot_dir"):
            eff = sc.effects()
            walls = (("floor", "side") if sc.sidewalls else ("floor",)) if "stresses" in eff else ()
            meta = {"scenario": sc.id, "fidelity": side["fidelity"], "effects": eff, "engine": "lammps",
                    "engine_version": self.version(), "contact": side["contact"],
                    "lammps_contact": side["lammps_contact"], "units": "d = rho_p = g = 1",
                    "frame": "x down-slope, z normal to the base; floor top at z = 0; walls at y = 0 and y = ly",
                    "force_convention": "force ON id1 FROM id2 (normal + tangential incl. dashpots); id2 = -1: wall"}
            try:
                written = dump.convert_dumps(
                    seg / "dumps", control["snapshot_dir"], idx, step_after=step0, dt=lc.dt, t0=t0, step0=step0,
                    box=(sc.lx, sc.ly, sc.lz - inputs.Z_FLOOR_BELOW), periodic=(True, not sc.sidewalls, False),
                    theta_deg=float(control["theta_deg"]), meta=meta, walls=walls)
            except ValueError as exc:
                return SegmentResult(False, "missing_output", f"snapshot conversion failed: {exc}", {}, rc, wall)
            idx += len(written)
        write_checkpoint(Path(control["save"]), Path(paths["restart_out"]),
                         {"t": end["t"], "step": end["iter"], "dt": lc.dt})
        if control.get("end_z"):  # the end state's heights, for the layering diagnostic
            try:
                _, _, cols, data = dump.read_dump(Path(paths["end_dump"]))
                np.save(control["end_z"], data[:, cols.index("z")])
            except (ValueError, OSError):
                pass  # a diagnostic: without the file the lifecycle skips this segment's check
        steps = int(end["iter"]) - step0
        stop = "t_end" if end["t"] >= float(control["t_end"]) - 1e-6 * lc.dt else (
            "ke_below" if control.get("stop_ke") is not None else "t_end")
        status = dict(ok=True, t=end["t"], iter=int(end["iter"]), steps=steps, wall_s=wall,
                      steps_per_s=steps / max(wall, 1e-9), stop=stop, ke=end["ke"], h=end["h"],
                      u_mean=end["u_mean"], snapshots=written, snapshot_index=idx, engine="lammps",
                      engine_version=self.version(), ranks=self.ranks)
        _atomic_json(status_path, status)
        shutil.rmtree(seg, ignore_errors=True)  # inputs/logs are reproducible; the log is in run.log
        return SegmentResult(True, None, "", status, rc, wall)


def _write_energy(raw: Path, out: Path, step0: int) -> None:
    """The lifecycle's CSV: rows after the segment's first step (fix print also prints at setup)."""
    rows = ["t,KE,h,u_mean,steps"]
    if raw.exists():
        for ln in raw.read_text().splitlines():
            if ln and not ln.startswith(("#", "t,")) and int(float(ln.rsplit(",", 1)[1])) > step0:
                rows.append(ln)
    atomic_write_text(out, "\n".join(rows) + "\n")


def _errors(log: Path, output: list[str]) -> str:
    """LAMMPS's own ERROR lines (its log file, else what it printed), or "" if there are none."""
    try:
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        lines = []
    err = [ln for ln in lines if ln.startswith("ERROR")] or [ln for ln in output if ln.startswith("ERROR")]
    return " | ".join(dict.fromkeys(err[-2:]))


def _stepped(raw_energy: Path, step0: int) -> bool:
    """Did the segment make a step (a logged row after its first step)?"""
    try:
        rows = [ln for ln in raw_energy.read_text().splitlines() if ln and not ln.startswith(("#", "t,"))]
    except OSError:
        return False
    return any(int(float(ln.rsplit(",", 1)[1])) > step0 for ln in rows)


