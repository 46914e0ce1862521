"""The lab PC's program (Rpl.c, Appendix A.2) in a working folder: the
procedures that read and write the lab's files, and the upload.

:class:`LabPC` is a core Session (nsklab.host.core.session) with a working
folder: read_parameter() (addresss.c), read_data_from_file() (aaa.c),
read_traj_from_file() / download() (traj.tra), test(), and the upload
(aaact.c, aaaref.c, the sidecar and the record).  Where the seed is wrong,
the port says so:
  - after read_parameter() a controlflag still 7 (home) would never track:
    test() selects PD (10) and says so.
  - read_parameter() first emptied aaact.c (fopen "w"): the upload now keeps
    earlier files as numbered backups instead.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import re
import stat
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nsklab import traj
from nsklab.firmware import T2C, TS, Firmware, build_info, write_address_c
from nsklab.host.core.controllers import FLAG_NAMES, flag_name
from nsklab.host.core.experiment import RPL_NPTS, RunResult, run
from nsklab.host.core.recording import Recorder
from nsklab.host.core.runner import seconds
from nsklab.host.core.session import Session
from nsklab.host.core.spec import SECTION_5_2, ExperimentSpec
from nsklab.host.interrupts import held_sigint
from nsklab.host.lab import files as labfiles
from nsklab.host.lab.record import emulator_version, record_bytes, record_name, sidecar_name
from nsklab.plant import NSKArm
from nsklab.traj import safefile
from nsklab.traj.atomic import check_replaceable, make_folder, stream_error, write_bytes, write_generation, write_text
from nsklab.traj.safefile import resolved


def init_workdir(folder, overwrite: bool = False) -> list[str]:
    """`rpl init`: a working set of lab files (address.c, addresss.c with
    Section 5.2's gains, aaa.c for the sine experiment with ACD saving in mode
    5, traj.tra with the thesis's sine).  Existing files are kept unless
    `overwrite`; returns the files written."""
    folder = Path(folder)
    made = not os.path.lexists(folder)
    make_folder(folder)
    written = []
    try:
        _write_set(folder, overwrite, written)
    except BaseException:  # a full disk midway: no partial set that looks like a lab folder
        for name in written if not overwrite else ():  # (with --force the files replaced are not restored)
            note = [traj.tra.points_name(folder / name)] if name == "traj.tra" else []
            for p in [folder / name, *note]:
                try:
                    if stat.S_ISREG(os.lstat(p).st_mode):  # a FIFO or folder there is the user's, refused, kept
                        os.unlink(p)  # (the sixth probe: a refused init removed the FIFO traj.tra.json it named)
                except FileNotFoundError:
                    pass
        if made and not any(folder.iterdir()):
            folder.rmdir()
        raise
    return written


def _write_set(folder: Path, overwrite: bool, written: list) -> None:
    def want(name):
        return overwrite or not (folder / name).exists()

    for name in ("address.c", "addresss.c", "aaa.c", "traj.tra"):  # all checked before any is written (the
        if want(name):  # fourteenth probe: `init --force` with a FIFO traj.tra wrote address.c and addresss.c, then
            check_replaceable(folder / name)  # refused)
    if want("traj.tra"):
        check_replaceable(traj.tra.points_name(folder / "traj.tra"))
    if want("address.c"):
        write_address_c(folder / "address.c")
        written.append("address.c")
    if want("addresss.c"):
        write_text(folder / "addresss.c", labfiles.parameter_text(Firmware(), SECTION_5_2))
        written.append("addresss.c")
    if want("aaa.c"):
        labfiles.write_experiment(folder / "aaa.c", labfiles.Experiment(0.8, 0.2, 0.8, 0.2, 2, 5, "aaact.c"))
        written.append("aaa.c")
    if want("traj.tra"):
        written.append("traj.tra")  # (its note beside it: one generation)
        traj.write_tra(folder / "traj.tra", traj.sine(0.8, 0.2, 0.8, 0.2))


class LabPC(Session):
    """One lab session in a working folder, with the lab's files."""

    def __init__(self, workdir=".", impl: str = "c", speed: float | None = 1.0, friction: str = "lugre",
                 payload: float = 0.0, arm: NSKArm | None = None):  # fmt: skip
        super().__init__(impl=impl, speed=speed, friction=friction, payload=payload, arm=arm)
        self.workdir = Path(workdir)
        self.workdir_absolute = Path(os.path.abspath(workdir))  # named in messages once the folder may be gone
        self.experiment: labfiles.Experiment | None = None
        self.uploads: list[labfiles.Upload] = []
        self.background_uploads = False  # the shell writes uploads off the executive thread
        self.npts, self.nstay = RPL_NPTS, 0  # Rpl.c's nPts (2000: the circle's 4 s) and nStayPts
        self.uploaded: dict[str, tuple] = {}  # file -> ((mode, sha256 of the records), t [s]) of its last upload
        self.protected: tuple = ()  # files an upload never replaces beyond the lab's inputs (the script, the recording)
        self.writers: list[threading.Thread] = []  # uploads being written on their own threads (the shell's)
        self.read_files: set[Path] = set()  # every file a procedure read (load, params, exp): inputs of the session too
        self.failed_uploads: list[tuple[str, str]] = []  # ("rescued" | "lost", message) of uploads that failed

    def path(self, name) -> Path:
        """`name` in the working folder; a name that leads outside it (an
        absolute path, ``..``) is refused, as aaa.c's saveto is confined."""
        p = self.workdir / Path(name)
        root = resolved(self.workdir)
        if Path(name).is_absolute() or not (resolved(p) == root or root in resolved(p).parents):
            raise labfiles.LabFileError(f"{name}: files are read and written inside the working folder {self.workdir}; "
                                        "give a name in it (e.g. aaact.c)")  # fmt: skip
        return p

    def unuploaded_records(self) -> int:
        """The records in the DSP's save buffer that no upload of this
        session wrote (0 when nothing was saved, or all of it was uploaded)."""
        try:
            data = saved_data(self)
        except labfiles.LabFileError:  # nothing saved (no save mode)
            return 0
        if data.mode < 0 or not len(data.records):
            return 0
        return 0 if any(f == save_fingerprint(data) for f, _ in self.uploaded.values()) else len(data.records)

    def mark_kept(self, name, data: labfiles.SavedData) -> None:
        """Count what was saved as kept in `name` (an upload, or a script's rescue file)."""
        self.uploaded[os.fspath(name)] = (save_fingerprint(data), self.ex.time)

    def session_inputs(self) -> tuple:
        """The files an upload never replaces beyond the lab's INPUT_FILES:
        the script, the recording, and every file a procedure read (a
        trajectory `load` made current, its note, a `params` or `exp` file)."""
        return (*self.protected, *self.read_files)

    # -- RPL procedures with files (generators) ---------------------------------------------
    def read_parameter(self, name="addresss.c"):
        """Load the parameter file: each value written, then 0.1 s (as the seed)."""
        entries = yield from self.off_tick(lambda: labfiles.read_addresses(self.path(name), self.workdir))
        self.read_files.add(self.path(name))
        writes = labfiles.check_parameters(self.fw, entries, name)
        yield from self.apply_parameters(writes, name)

    def read_data_from_file(self, name="aaa.c"):
        e = yield from self.off_tick(lambda: labfiles.read_experiment(self.path(name), self.workdir))
        self.read_files.add(self.path(name))
        self.experiment = e
        self.ex.put("VF_controlflag1", e.controller)
        self.ex.put("VF_csaveflag1", e.save)
        self.say(
            f"[Amp1:{e.amp1:g} Freq1:{e.freq1:g} Amp2:{e.amp2:g} Freq2:{e.freq2:g} "
            f"ctr:{e.controller:g} save:{e.save:g} saveto:{e.saveto}]"
        )

    def read_traj_from_file(self, name="traj.tra", points: int | None = None):
        """read_traj_from_file(), then VI_PTS by one rule: `points` when
        given (the shell's ``load FILE --points N``), else what the emulator
        noted beside the file it wrote (traj.tra.json), else the seed's
        nPts + nStayPts (Rpl.c: nPts = 2000, the circle's 4 s, until a
        Download_sin() sets it; nStayPts = 0)."""
        path = self.path(name)
        rows, noted = yield from self.off_tick(
            lambda: (traj.read_tra(path, self.workdir), traj.points_beside(path, self.workdir))
        )
        self.read_files |= {path, Path(traj.tra.points_name(path))}  # the file and its note: never an upload's
        if points is not None:
            source = "given"
        elif noted is not None:
            points, source = noted, f"from {os.path.basename(traj.tra.points_name(name))}"
        else:
            points, source = self.npts + self.nstay, "Rpl.c's nPts + nStayPts: no traj.tra.json beside it"
        traj.cover_points(rows, points, name, source)
        self.load_trajectory(rows, points, {"kind": "file", "file": name}, name)
        self.say(f"{name}: {len(rows)} rows, {self.points} points per cycle ({source})")

    def download(self, trajectory: traj.Trajectory, name="traj.tra"):
        """Write a generated trajectory to traj.tra and read it back (Download_sin).
        An earlier traj.tra is kept as traj.tra.N, moved only once the new
        file is on disk (and never when the procedure is refused)."""
        backups = traj.write_tra(self.path(name), trajectory)
        if backups:
            self.say(f"earlier {name} kept as {os.path.basename(backups[0])}")
        self.npts = trajectory.points  # Download_sin(): nPts=1.0/(tmp1*Ts);
        yield from self.read_traj_from_file(name)
        self.points = trajectory.points
        self.trajectory_info = dict(trajectory.params, points=trajectory.points)

    def test(self):
        """Rpl.c's test(): home, parameters, experiment, trajectory, the run
        until the cycles are done (keys work), hold, upload."""
        self.ex.slave_trigger(0.0)
        self.ex.torque_mode_on()
        self.ex.put("VF_controlflag", 99.0)
        yield seconds(0.1)
        yield from self.go_point()
        yield from self.read_parameter()
        if self.fw["VF_controlflag"] == 7.0:
            self.ex.put("VF_controlflag", 10.0)
            self.say("controlflag was still 7 (home) after the parameters: PD (10) selected; F1-F10 choose another")
        yield from self.read_data_from_file()
        yield from self.read_traj_from_file()
        name = self.experiment.saveto if self.experiment else "aaact.c"
        # the upload's names and folder checked before the run, not after it: a refusal loses nothing saved
        check_upload_target(self.path(name), self.path(labfiles.reference_path(name)), self.session_inputs())
        self.say(self.save_window(name))
        yield from self.track(cycles=None)
        if labfiles.save_mode_of(self.fw) is None:
            # no F12: Rpl.c's RPL() calls Upload_Table1() all the same, which writes
            # an empty aaact.c (no branch for the save flag) and the whole aaaref.c
            reference = labfiles.reference_path(name)
            up = labfiles.write_upload(labfiles.capture(self.fw, self.points, empty=True), self.path(name),
                                       self.path(reference))  # fmt: skip
            self.uploads.append(up)
            self.say(f"nothing was saved (no F12): {name} written empty and {reference} with the table, as "
                     "Rpl.c's Upload_Table1() does")  # fmt: skip
            return
        self.upload(name, background=self.background_uploads)

    def save_window(self, name: str) -> str:
        """When F12 must come in test()'s run (which starts at the next tick):
        before the last PD cycle's end, whose cycle end switches to aaa.c's
        controller and save mode for 7 cycles (servo.c's end_of_cycle)."""
        cycles = self.fw["VF_CYCNUM"] if self.fw["VF_CYCNUM"] >= 1 else 1  # as track() counts them
        start = self.ex.tick_count
        last = math.floor((start + cycles * self.points - 2) * TS * 10) / 10  # s, the last safe tenth
        e = self.experiment
        then = (
            f"controller {flag_name(e.controller)}, save mode {e.save:g}" if e else "aaa.c's controller and save mode"
        )
        return (f"test: {cycles:g} cycles of {self.points} points under {flag_name(self.fw['VF_controlflag'])} from "
                f"t = {start * TS:.1f} s -- press F12 before t = {last:.1f} s to record 7 cycles into {name} ({then} "
                f"from the next cycle end; F2 switches to ACD at once); test() then uploads by itself")  # fmt: skip

    # -- files ----------------------------------------------------------------------------
    def upload(self, name="aaact.c", reference=None, background: bool = False):
        """Upload_Table1(): what was saved to `name`, the table to `reference`
        (by default aaaref.c beside aaact.c, NAME.aaaref.c beside any other
        NAME: labfiles.reference_name).  The data is copied at once; with
        `background` the files are formatted and written on another thread, so
        that the ticks are not held up.  The same save to the same file again
        writes nothing (test() uploads by itself; a manual 'upload' after it
        would only add a generation)."""
        if os.path.basename(os.fspath(name)) in ("", ".", ".."):  # the tenth probe: `upload x.c/` named a table
            # x.c/.aaaref.c (the eleventh: `upload x.c/.`, x.c/..aaaref.c)
            raise labfiles.LabFileError(f"{name}: names a folder, not a file; the upload needs a file name "
                                        "(e.g. aaact.c)")  # fmt: skip
        reference = labfiles.reference_path(name) if reference is None else reference
        if folder_exists(self.workdir):  # before anything moves
            target, table = self.path(name), self.path(reference)
            check_upload_target(target, table, self.session_inputs())
        else:  # the working folder was removed under the session: nothing here can make it again, so the save goes
            # to a rescue file, said (the fourth probe: "create it first", or Python's bare "[Errno 2]" of a removed
            # current folder, left the records to the session's end); a name out of the folder is still refused
            for given in (name, reference):
                if Path(given).is_absolute() or ".." in Path(given).parts:
                    raise labfiles.LabFileError(f"{given}: files are read and written inside the working folder "
                                                f"{self.workdir}; give a name in it (e.g. aaact.c)")  # fmt: skip
            target, table = self.workdir / name, self.workdir / reference
        pending = capture_upload(self, name, reference)
        earlier = self.uploaded.get(os.fspath(name))
        if earlier is not None and earlier[0] == save_fingerprint(pending.data):
            self.say(f"{name} already holds this save (uploaded at t = {earlier[1]:.1f} s); nothing was saved since "
                     "-- F12 during a run saves again, 'upload OTHER.c' writes it under another name")  # fmt: skip
            return None
        self.mark_kept(name, pending.data)

        def write():
            with held_sigint():  # a Ctrl-C as the set is written lands after it (and its line): never dropped
                return write_set()

        def write_set():
            try:
                up = write_or_rescue(pending, target, table)
            except OSError as exc:  # UploadFailed names the rescue file; RescueFailed says what was lost
                self.failed_uploads.append(("lost" if isinstance(exc, RescueFailed) else "rescued", str(exc)))
                self.say(str(exc))
                return None
            self.uploads.append(up)
            backups = f" (earlier kept as {', '.join(os.path.basename(b) for b in up.backups)})" if up.backups else ""
            self.say(f"uploaded {up.records} records of save mode {up.mode} to {name}, table to {reference}{backups}")
            return up

        if not background:
            return write()
        # not a daemon (a thread made by the daemon ticking thread would be one): the upload is never cut by the
        # session's end -- the third probe: `upload foo.c` piped just before `quit` was never written
        writer = threading.Thread(target=write, name="upload", daemon=False)
        self.writers.append(writer)
        writer.start()
        return None

    def finish_uploads(self) -> None:
        """Wait for the uploads still being written (the shell's, on their own threads)."""
        for writer in self.writers:
            writer.join()
        self.writers.clear()


def sidecar_info(session: Session, data: labfiles.SavedData, name, reference) -> dict:
    """The upload's sidecar: what aaact.c itself cannot say."""
    fw = session.fw
    arm = session.arm
    columns = labfiles.upload_columns(data.mode)
    scale = {c: 1.0 for c in columns}
    if data.mode == 0:
        scale.update({"VF_z01/t2c_1": 1 / T2C[0], "VF_z02/t2c_2": 1 / T2C[1]})
    actions = session.recorder.actions if session.recorder else []
    flags = sorted({float(fw["VF_controlflag"])} | {float(v) for _, n, v, _ in actions if n == "VF_controlflag"})
    return {
        "upload": os.path.basename(os.fspath(name)),
        "reference": os.path.basename(os.fspath(reference)),
        "save_mode": data.mode,
        "records": int(len(data.records)),
        "columns": [
            {"name": c, "unit": labfiles.UNITS.get(c.split("/")[0], ""), "scale": scale[c]} for c in columns
        ],  # fmt: skip
        "controllers": [{"flag": f, "name": FLAG_NAMES.get(int(f), str(f))} for f in flags if f == f],
        "trajectory": session.trajectory_info,
        "points": session.points,
        "gains": {n: fw[n] for n in SECTION_5_2},
        "plant": {
            "friction": arm.friction_name,
            "mode": arm.mode,
            "substeps": arm.substeps,
            "payload_kg": arm.payload,
            "p": [arm.params.p1, arm.params.p2, arm.params.p3],
        },
        "firmware": {"implementation": session.impl, **build_info()},
        "stages": session.stage_descriptions,
        "emulator_version": emulator_version(),
        "record_file": os.path.basename(record_name(name)),
        "record_sha256": None,
    }


@dataclass
class PendingUpload:
    """An upload copied out of the firmware between ticks, to be written off the tick."""

    data: labfiles.SavedData
    recorder: Recorder | None
    info: dict


def saved_data(session: Session) -> labfiles.SavedData:
    """What the DSP's save buffer holds, copied out (labfiles.capture; a
    LabFileError when the save mode saves nothing)."""
    fw = session.fw
    if fw["k"] == 0 and session.saved_k:  # a stop reset k; TF_output still has the data
        return labfiles.capture(fw, session.points, k=session.saved_k, mode=session.saved_mode)
    return labfiles.capture(fw, session.points)


def capture_upload(session: Session, name="aaact.c", reference="aaaref.c") -> PendingUpload:
    """Copy what was saved, the table and the record out of `session` (fast:
    do it between ticks).  A stop that reset k keeps what was saved."""
    data = saved_data(session)
    recorder = session.recorder.frozen() if session.recorder is not None else None
    info = sidecar_info(session, data, name, reference)
    if recorder is not None and recorder.failure:  # the lab files are whole; only the replay record is gone
        info["record_lost"] = f"{recorder.failure}: this upload has no record"
        session.say(f"{name}: {info['record_lost']} (its aaact.c and aaaref.c are whole: rpl replay --lab checks "
                    "them)")  # fmt: skip
        recorder = None
    return PendingUpload(data, recorder, info)


INPUT_FILES = ("traj.tra", "traj.tra.json", "aaa.c", "addresss.c", "address.c")
"""The lab files a session reads: an upload never replaces one of them."""


def set_paths(path, reference) -> dict[str, Path]:
    """The files of one upload: aaact.c, aaaref.c, the sidecar and the record."""
    path = Path(path)
    return {"upload": path, "reference": Path(reference), "sidecar": Path(sidecar_name(path)),
            "record": Path(record_name(path))}  # fmt: skip


TABLE_NAME = re.compile(r"(?:^|\.)aaaref\.c(?:\.[0-9]+)?$", re.IGNORECASE)
"""The name of an upload set's reference table: aaaref.c, NAME.aaaref.c, and their generations (aaaref.c.1)."""


def generation_of(path) -> str | None:
    """The upload set `path` is an earlier generation of (``aaact.c.2`` ->
    ``aaact.c``: a later upload moved it there, its table as aaaref.c.2), or
    None.  Written over, its files would move on while its table stays."""
    p = Path(path)
    m = re.fullmatch(r"(.+)\.([0-9]+)", p.name)
    if m is None or not os.path.lexists(p):
        return None
    return m[1] if os.path.lexists(p.parent / m[1]) or os.path.lexists(sidecar_name(p)) else None


def set_member_role(path) -> str | None:
    """What `path`'s name is to an upload set or a sweep, by the name alone
    (and, for a generation, the set beside it) -- a sweep's file, an upload
    set's table or record, an earlier generation of a set -- or None.  The
    one list of names that neither an upload (check_upload_target) nor a
    trajectory (check_trajectory_target) may take; each adds the rules of
    its own kind of file."""
    p = Path(path)
    name = p.name.lower()
    if name in ("sweep.json", "results.csv"):
        return "the name of a sweep's file"
    if TABLE_NAME.search(name):
        return "the name of a reference table of an upload set (aaaref.c, NAME.aaaref.c or a generation of one)"
    if name.endswith(".rec.npz"):
        return f"the name of a record of an upload set ({p.name[:-8]}'s)"
    earlier = generation_of(p)
    if earlier is not None:
        return f"an earlier generation of the upload set {earlier} (a later upload or trajectory moved it there)"
    return None


def _is_sidecar(path) -> bool:
    """`path` is an emulator upload's sidecar (a JSON object with a save mode), not a traj.tra's note."""
    try:
        info = safefile.read_json(path, 1 << 20, 8, None, "a sidecar")
    except (traj.LabFileError, OSError):
        return False
    return isinstance(info, dict) and "save_mode" in info


HISTORY_NAME = ".rpl_history"  # nsklab.host.shell.history.NAME, the shell's file in the working folder


def check_trajectory_target(path) -> None:
    """`rpl traj -o NAME`: NAME and its note (NAME.json) are written as one
    generation, an earlier pair moved to NAME.N; refused before anything is
    written when NAME is a lab input the session reads (aaa.c, addresss.c,
    address.c) or a member of an upload set (its log, sidecar, record or
    table: moving two of its four files would split it)."""
    p = Path(path)
    name = p.name.lower()
    role = set_member_role(p)  # the names an upload may not take either
    if role is not None or name in ("aaa.c", "addresss.c", "address.c"):
        role = role or "an input of the lab session"
    elif name == HISTORY_NAME:  # the tenth probe: a trajectory became the next shell's history
        role = "the shell's typed-line history"
    elif os.path.lexists(record_name(p)) or _is_sidecar(sidecar_name(p)):
        role = "the log of an upload set (its sidecar and record are beside it)"
    elif os.path.lexists(p.parent / labfiles.reference_name(p.name)) and os.path.lexists(p):
        role = f"the log of a lab upload set (its table {labfiles.reference_name(p.name)} is beside it)"
    elif name.endswith(".json") and _is_sidecar(p):
        role = "the sidecar of an upload set"
    elif name.endswith(".json") and os.path.lexists(p.parent / p.name[:-5]):
        role = f"the note (or sidecar) of {p.name[:-5]}"
    if role is None:
        from nsklab.host.batch.placement import sweep_above

        found = sweep_above(path)  # a sweep's results.csv, sweep.json or chunk files
        if found is not None:
            role = f"in {found[0]}, a sweep's folder ({found[1]})"
    if role is not None:
        raise labfiles.LabFileError(f"{path}: is {role}; a trajectory written there would replace or split it "
                                    "-- choose another name (e.g. traj.tra or circle.tra)")  # fmt: skip


def check_upload_target(path, reference, inputs=()) -> None:
    """Before a run: the upload's folder exists and can be written, and none
    of its files is a folder, another member of the set or an input of the
    session (`inputs`, and the working folder's INPUT_FILES).  Raises
    LabFileError naming the file and what to do."""
    paths = set_paths(path, reference)
    folder = resolved(paths["upload"]).parent
    protected = {Path(os.path.realpath(p)) for p in inputs}  # realpath: a looping input is no target either
    for base in {folder, resolved(paths["reference"]).parent}:
        protected |= {Path(os.path.realpath(base / name)) for name in (*INPUT_FILES, HISTORY_NAME)}  # the shell's too
    for p in paths.values():
        stream_error(p)  # /dev/stdout, /proc/self/fd/1: no file to upload to (the eighth probe)
        parent = resolved(p).parent
        if not parent.is_dir():
            raise labfiles.LabFileError(f"{p}: the folder {p.parent} does not exist (create it first)")
        if not os.path.isdir(p.parent):  # as the kernel walks it: `nosuch/../x.c` resolves to x.c but opens no file
            raise labfiles.LabFileError(f"{p}: the folder {p.parent} cannot be reached (a folder on its way does not "
                                        "exist); give the name without it")  # fmt: skip
        if not os.access(parent, os.W_OK | os.X_OK):
            raise labfiles.LabFileError(f"{p}: the folder {p.parent} cannot be written (make it writable, or name a "
                                        "file in another folder)")  # fmt: skip
        if p.is_dir():
            raise labfiles.LabFileError(f"{p}: is a folder; the upload needs a file name (e.g. aaact.c)")
        if p.exists() and not p.is_file():  # a link counts by what it leads to (the sixth probe: /dev/stdout)
            link = "a symlink to " if p.is_symlink() else ""
            raise labfiles.LabFileError(f"{p}: is {link}a FIFO or a device, not a regular file; the upload needs a "
                                        "file name")  # fmt: skip
        if resolved(p) in protected:
            raise labfiles.LabFileError(
                f"{p}: is an input of this session ({p.name}); the upload would overwrite it -- choose another name"
            )
    from nsklab.host.batch.placement import sweep_above

    found = sweep_above(paths["upload"])  # a sweep's results.csv, sweep.json, chunks
    if found is not None:
        raise labfiles.LabFileError(f"{paths['upload']}: is in {found[0]}, a sweep's folder ({found[1]}); the "
                                    "sweep's next run would replace or mix with the upload -- choose a folder "
                                    "outside it")  # fmt: skip
    role = set_member_role(paths["upload"])
    if role is not None:
        raise labfiles.LabFileError(f"{paths['upload']}: is {role}; the upload would replace or split it -- choose "
                                    "another name (e.g. run2.c)")  # fmt: skip
    if paths["upload"].name.endswith(".json"):  # read as another set's sidecar, or moved as one
        raise labfiles.LabFileError(f"{paths['upload']}: is the name of a sidecar of an upload set "
                                    f"({paths['upload'].name[:-5]}'s); the upload would replace or be taken for "
                                    "it -- choose another name (e.g. run2.c)")  # fmt: skip
    if resolved(paths["upload"]) == resolved(paths["reference"]):
        raise labfiles.LabFileError(
            f"{paths['upload']}: is the upload's own reference table; the upload would overwrite it -- "
            "choose another name"
        )


def write_upload_set(pending: PendingUpload, path, reference) -> labfiles.Upload:
    """Write aaact.c, aaaref.c, the record and the sidecar of `pending` as
    one generation: every file staged first, the earlier set kept whole
    (aaact.c.N, aaaref.c.N, aaact.c.N.json, aaact.c.N.rec.npz), then the new
    files put in place, the sidecar last; the sidecar holds the sha256 of
    each file of its set."""
    paths = set_paths(path, reference)
    members = labfiles.upload_members(pending.data, paths["upload"], paths["reference"])
    up, ref = os.fspath(paths["upload"]), os.fspath(paths["reference"])
    info = dict(pending.info)
    digests = {os.path.basename(m[0]): hashlib.sha256(m[1].encode()).hexdigest() for m in members}
    if pending.recorder is not None:
        data = record_bytes(pending.recorder, pending.data.records, pending.data.mode)
        members.append((os.fspath(paths["record"]), data, lambda n: record_name(f"{up}.{n}")))
        digests[paths["record"].name] = info["record_sha256"] = hashlib.sha256(data).hexdigest()
        info["record_ticks"] = pending.recorder.ticks()
    info["sha256"] = digests
    sidecar = json.dumps(info, indent=2, sort_keys=True) + "\n"
    members.append((os.fspath(paths["sidecar"]), sidecar, lambda n: sidecar_name(f"{up}.{n}")))
    backups = write_generation(members)
    return labfiles.Upload(pending.data.mode, len(pending.data.records), up, ref, tuple(backups))


def folder_exists(folder) -> bool:
    """Whether `folder` is a folder that still exists: "." (or any name
    reached through it) of a removed current folder still answers stat(), with
    no link left to it (the fifth probe: `rm -rf` of the current folder
    under `rpl shell --script` went past os.path.isdir('.'))."""
    try:
        st = os.stat(folder)
    except OSError:
        return False
    return stat.S_ISDIR(st.st_mode) and st.st_nlink > 0


def save_fingerprint(data: labfiles.SavedData) -> tuple[int, str]:
    """(save mode, sha256 of the records): what tells one save from another."""
    return data.mode, hashlib.sha256(data.records.tobytes()).hexdigest()


class UploadFailed(OSError):
    """Writing an upload failed after the run; the data is in `rescue`."""

    def __init__(self, message: str, rescue: str):
        super().__init__(message)
        self.rescue = rescue


class RescueFailed(OSError):
    """Neither the upload nor its rescue file could be written anywhere: the
    run's data is lost; the message says what was lost and why."""


def _lost(pending: PendingUpload) -> str:
    data = pending.data
    ticks = f" and the record of {pending.recorder.ticks()} ticks" if pending.recorder is not None else ""
    saved = f"{len(data.records)} records of save mode {data.mode}" if data.mode >= 0 else "no saved records"
    return f"{saved}, the reference table ({data.points} rows){ticks}"


def rescue_upload(pending: PendingUpload, folder) -> str:
    """Keep an upload that could not be written: one .npz with the saved
    records (`saved`, `mode`), the reference table (`tables`, `points`) and
    the record's arrays, in `folder` or, failing that, the system's
    temporary folder: written to a temporary name, fsynced, then renamed,
    so that no partial file of any name is left.  Returns its name; raises
    RescueFailed (what was lost, and why) when it can be written nowhere."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    data = pending.data
    arrays = {"saved": data.records, "mode": np.int64(data.mode), "points": np.int64(data.points),
              "tables": np.stack(data.tables)}  # fmt: skip
    if pending.recorder is not None:
        arrays["record"] = np.frombuffer(
            record_bytes(pending.recorder, pending.data.records, pending.data.mode), np.uint8
        )
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    failures = []
    for place in (Path(folder), Path(tempfile.gettempdir())):
        n = 0
        while (target := place / f"rpl-rescue-{stamp}-{os.getpid()}{f'-{n}' if n else ''}.npz").exists():
            n += 1  # never over an earlier rescue
        try:
            write_bytes(target, buffer.getvalue())  # temporary file, fsync, rename; removed on failure
            return os.fspath(target)
        except OSError as exc:
            failures.append(f"{place}: {exc.strerror or exc}")
    raise RescueFailed(f"the run's data is lost ({_lost(pending)}): no rescue file could be written "
                       f"({'; '.join(failures)})")  # fmt: skip


def write_or_rescue(pending: PendingUpload, path, reference) -> labfiles.Upload:
    """write_upload_set, or UploadFailed naming the rescue file, or
    RescueFailed when the rescue cannot be written either."""
    try:
        return write_upload_set(pending, path, reference)
    except OSError as exc:
        why = exc.strerror or exc
        try:
            rescue = rescue_upload(pending, Path(path).parent)
        except RescueFailed as lost:
            raise RescueFailed(f"upload to {path} failed ({why}); {lost}") from None
        raise UploadFailed(f"upload to {path} failed ({why}); the run's data is kept in {rescue}",
                           rescue) from None  # fmt: skip


def workdir_gains(workdir) -> tuple[tuple[str, float], ...] | None:
    """The parameters of the working folder's addresss.c, checked against
    this firmware's map (None when there is none)."""
    path = Path(workdir) / "addresss.c"
    if not path.exists():
        return None
    return tuple(labfiles.check_parameters(Firmware(), labfiles.read_addresses(path, workdir), "addresss.c"))


def write_run_files(result: RunResult, path="aaact.c", reference=None) -> labfiles.Upload:
    """The optional step after a run: its upload (aaact.c, aaaref.c beside
    it, the sidecar and the record), as the lab's Upload_Table1() wrote it."""
    reference = labfiles.reference_path(path) if reference is None else reference
    pending = capture_upload(result.session, os.fspath(path), os.fspath(reference))
    pending.info["result"] = result.row  # the run's figures at full precision, as rpl run --json gives them
    pending.info["experiment"] = spec_data(result.spec)
    if result.timeline is not None:
        pending.info["windows"] = {name: list(w) for name, w in result.timeline.windows.items()}  # ticks [start, end)
    result.upload = write_or_rescue(pending, path, reference)
    return result.upload


def spec_data(spec: ExperimentSpec) -> dict:
    """The spec as JSON data (the sidecar's "experiment")."""
    data = dataclasses.asdict(spec)
    data["stages"] = list(spec.stages)
    return data


def workdir_spec(workdir, spec: ExperimentSpec) -> ExperimentSpec:
    """The spec with the working folder's addresss.c as its gains (unless it gives them)."""
    if spec.gains is None:
        spec = dataclasses.replace(spec, gains=workdir_gains(workdir))
    return spec


def run_timeline(workdir, spec: ExperimentSpec):
    """`rpl run --dry-run`: the timeline the run would follow in `workdir` (nothing written)."""
    from nsklab.host.core.experiment import trajectory_rows
    from nsklab.host.core.spec import section_5_2_gains
    from nsklab.host.core.timeline import compile_spec

    spec = workdir_spec(workdir, spec) if Path(workdir, "addresss.c").exists() else spec
    rows, points, _ = trajectory_rows(spec, workdir)
    return compile_spec(spec, rows, points, section_5_2_gains() if spec.gains is None else spec.gains)


def run_in_workdir(workdir, spec: ExperimentSpec, out="aaact.c", upload: bool = True, progress=None,
                   interrupted=None, inputs=()) -> RunResult:  # fmt: skip
    """`rpl run`: the working folder's missing lab files written, its
    addresss.c as the gains (unless the spec gives them), the run, then
    (with `upload`) the lab files of the run; `out` is relative to `workdir`."""
    workdir = Path(workdir)
    target = Path(out) if Path(out).is_absolute() else workdir / out
    if upload:  # refused before anything runs or is written
        make_folder(workdir)  # a new working folder, as `rpl init` makes it
        files = [] if spec.traj in ("sin", "circle") else [workdir / spec.traj]
        files += [Path(traj.tra.points_name(f)) for f in files] + [Path(f) for f in inputs]  # its note, the plans
        check_upload_target(target, labfiles.reference_path(target), files)
        init_workdir(workdir)  # writes only the missing lab files
        spec = workdir_spec(workdir, spec)
    elif os.path.lexists(workdir / "addresss.c"):  # --no-upload writes nothing, not even the default lab files
        spec = workdir_spec(workdir, spec)  # (without an addresss.c: Section 5.2's gains, as init would write)
    result = run(spec, workdir, progress=progress, interrupted=interrupted)
    saved = result.session.saved_k or result.session.fw["k"]
    if upload and (saved or not result.interrupted):  # Ctrl-C before anything was saved: nothing to upload
        write_run_files(result, target)
    return result
