"""The result of a simulation: labelled time series that save and load back.

Files are written atomically (to a temporary name in the same folder, then
renamed), so an interrupted write never leaves a half-written file behind.
A result file is read as if it came from someone else: its arrays' headers
are checked (kinds, sizes against the memory budget) before any data is
decompressed.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..common.budget import check_memory
from ..common.files import check_target, open_regular
from ..common.files import folder as check_folder
from ..exceptions import ConfigurationError, MobmanError
from .tables import write_csv

_SERIES = ("t", "q", "eta", "tau", "d", "d_hat", "y", "y_des", "ee", "ee_des")
#: Series a result may lack (files written before they existed): their defaults.
#: How a run ended (SimulationResult.status): completed and physically
#: meaningful, completed beyond a limit of its health, or stopped.
STATUSES: tuple[str, ...] = ("completed", "degraded", "diverged", "interrupted")
#: The two implementations of the loop a result can come from (SimulationResult.backend).
LOOPS: tuple[str, ...] = ("python", "compiled")
_OPTIONAL = ("tau_commanded", "friction", "q_measured", "eta_measured")
#: Every time series of a result, by attribute name.
SERIES = _SERIES + _OPTIONAL

#: Series only a run on the MuJoCo plant has (None on a run of the rolling
#: plant, and absent from its file), with their widths: the 6-DOF base, the
#: normal force on each contact geom (``contact_names``) and each wheel's slip.
PLANT_SERIES: tuple[str, ...] = ("base_pose", "contact_force", "wheel_slip")

#: Series only a run of the torque-limited QP (``controller.allocation = "qp"``)
#: has (None otherwise, and absent from the file): per sample the bounds it
#: held (k columns: -1 lower, +1 upper, 0 free) and the task-acceleration
#: deficit of y1 and y2 (:data:`QP_DEFICIT_COLUMNS`).
QP_SERIES: tuple[str, ...] = ("qp_active", "qp_deficit")

#: Series only a run of the rolling plant has (None on MuJoCo's, and absent
#: from older files): each support's normal load (``support_names``), the
#: friction coefficient each wheel needs and the centre of pressure's margin
#: to the support polygon's edge (:mod:`mobman_pin.sim.ground`).
GROUND_SERIES: tuple[str, ...] = ("support_normal", "wheel_friction", "zmp_margin")

#: Columns of qp_deficit: ||Phi_i etadot + Phidot_i eta - zeta_i|| of y1 and
#: y2 [m/s^2; rad/s^2 for a pose's orientation rows].
QP_DEFICIT_COLUMNS: tuple[str, ...] = ("y1", "y2")

#: Columns of base_pose: B's position [m] and yaw-pitch-roll angles [rad] in the world.
BASE_POSE_COLUMNS: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")

#: Columns of wheel_slip [m/s]: right and left wheel, longitudinal (along B's
#: heading) and lateral (along B's y).
WHEEL_SLIP_COLUMNS: tuple[str, ...] = ("right_long", "right_lat", "left_long", "left_lat")


@dataclass
class SimulationResult:
    """Time series of one closed-loop (or open-loop) simulation.

    Every array has time along axis 0, sampled at the control period.

    Attributes:
        t: Time (N,) in [s].
        q: Pinocchio configuration of the plant (N, nq).
        eta: Reduced velocity (N, k): actuated joint rates.
        tau: Torques that reached the plant from each sample on (N, k) in
            [N m]: after the actuators' lag and saturation when modelled.
        d: Disturbance torques applied at each sample (N, k) in [N m].
        d_hat: Observer estimate (N, k) in [N m]; zeros without observer.
        y: Outputs (N, p) of eq. 12 (NaN for an open-loop run).
        y_des: Desired outputs (N, p).
        ee: End effector in the world, x, y, z (N, 3) in [m] (files written
            before version 0.2 hold x, y only).
        ee_des: Desired end effector in the world (N, 3) in [m]; z is NaN
            where the policy gave only x, y.
        tau_commanded: Torques the controller commanded (N, k) [N m]; equal
            to tau without actuator models.
        friction: Joint friction torque at each sample (N, k) [N m].
        q_measured, eta_measured: What the controller saw (N, nq) and (N, k)
            when sensors are modelled; (N, 0) when it saw the exact state.
        base_pose: MuJoCo run only (None otherwise): B's pose (N, 6), x, y, z
            [m], roll, pitch, yaw [rad] (:data:`BASE_POSE_COLUMNS`).
        contact_force: MuJoCo run only: the ground's normal force [N] on
            each wheel and caster (N, c), columns named by ``contact_names``.
        wheel_slip: MuJoCo run only: each wheel's slip velocity (N, 4) [m/s]
            at its contact point (:data:`WHEEL_SLIP_COLUMNS`).
        support_normal: Rolling plant only (None otherwise): the ground's
            normal load [N] on each support (N, s), columns ``support_names``;
            negative where the ground would have to pull (the support lifts).
        wheel_friction: Rolling plant only: the friction coefficient [-]
            each wheel needs to roll (N, 2), right then left; inf where the
            ground would have to pull the wheel down.
        zmp_margin: Rolling plant only: the centre of pressure's signed
            distance [m] to the support polygon's edge (N,), positive inside.
        qp_active: QP run only (None otherwise): the bounds the torque QP
            held at each sample (N, k): -1 lower, +1 upper, 0 free.
        qp_deficit: QP run only: the task-acceleration deficit of y1 and y2
            (N, 2) (:data:`QP_DEFICIT_COLUMNS`).
        contact_names: The contact geoms of ``contact_force``'s columns.
        support_names: The supports of ``support_normal``'s columns.
        joint_names: Names of the k actuated joints in eta order.
        backend: Which implementation of the loop ran: "python" or
            "compiled" (:mod:`mobman_pin.compiled.bridge`).
        backend_reason: Why that one ran, in one line
            (:mod:`mobman_pin.sim.engine`); "" when unknown (a loaded file
            holds it in its metadata).
        partial: True if the run stopped early (interrupted or diverged).
        message: Why the run stopped, "completed" otherwise.
        metadata: Free-form JSON-serialisable information (scenario, versions).
        metrics: For a run that kept every Nth sample (record_every > 1),
            its :class:`~mobman_pin.results.metrics.TrackingMetrics` over every
            simulated sample, computed while it ran (``tracking_metrics``
            returns them); None when the series hold every sample.
        samples: How many samples the run simulated (more than ``len(t)``
            when it kept every Nth); None when unknown.
        health: Its :class:`~mobman_pin.results.health.Health` (measured by
            :func:`mobman_pin.sim.plant.simulate`); None when not measured
            (a loaded file keeps it in ``metadata["health"]``).
    """

    t: np.ndarray
    q: np.ndarray
    eta: np.ndarray
    tau: np.ndarray
    d: np.ndarray
    d_hat: np.ndarray
    y: np.ndarray
    y_des: np.ndarray
    ee: np.ndarray
    ee_des: np.ndarray
    tau_commanded: np.ndarray | None = None
    friction: np.ndarray | None = None
    q_measured: np.ndarray | None = None
    eta_measured: np.ndarray | None = None
    base_pose: np.ndarray | None = None
    contact_force: np.ndarray | None = None
    wheel_slip: np.ndarray | None = None
    qp_active: np.ndarray | None = None
    qp_deficit: np.ndarray | None = None
    support_normal: np.ndarray | None = None
    wheel_friction: np.ndarray | None = None
    zmp_margin: np.ndarray | None = None
    contact_names: tuple[str, ...] = ()
    support_names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    backend: str = "python"
    backend_reason: str = ""
    partial: bool = False
    message: str = "completed"
    metadata: dict = field(default_factory=dict)
    metrics: Any = None
    samples: int | None = None
    health: Any = None

    def __post_init__(self):
        n = len(self.t)
        defaults = {
            "tau_commanded": lambda: np.array(self.tau, dtype=float),
            "friction": lambda: np.zeros(np.shape(self.tau)),
            "q_measured": lambda: np.zeros((n, 0)),
            "eta_measured": lambda: np.zeros((n, 0)),
        }
        for name in _OPTIONAL:
            if getattr(self, name) is None:
                setattr(self, name, defaults[name]())
        for name in SERIES:
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape[:1] != (n,):
                raise ConfigurationError(
                    f"SimulationResult.{name} has shape {value.shape}; time must run along axis 0 with {n} samples"
                )
            setattr(self, name, value)
        self.joint_names = tuple(self.joint_names)
        self.contact_names = tuple(self.contact_names)
        self.support_names = tuple(self.support_names)
        self._check_plant_series()
        self._check_ground_series()
        self._check_qp_series()

    def _check_qp_series(self) -> None:
        """The QP's series are both there or neither is, each of its width."""
        present = [name for name in QP_SERIES if getattr(self, name) is not None]
        if not present:
            return
        if len(present) != len(QP_SERIES):
            missing = next(name for name in QP_SERIES if getattr(self, name) is None)
            raise ConfigurationError(f"SimulationResult.{missing} is missing: a QP run has {', '.join(QP_SERIES)}")
        widths = {"qp_active": self.tau.shape[1], "qp_deficit": len(QP_DEFICIT_COLUMNS)}
        for name in QP_SERIES:
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 2 or value.shape != (len(self.t), widths[name]):
                raise ConfigurationError(
                    f"SimulationResult.{name} has shape {value.shape}; expected ({len(self.t)}, {widths[name]})"
                )
            setattr(self, name, value)

    def _check_ground_series(self) -> None:
        """The rolling plant's ground series are all there or none is, each of its width."""
        present = [name for name in GROUND_SERIES if getattr(self, name) is not None]
        if not present:
            if self.support_names:
                raise ConfigurationError("SimulationResult.support_names are given without support_normal")
            return
        if len(present) != len(GROUND_SERIES):
            missing = next(name for name in GROUND_SERIES if getattr(self, name) is None)
            raise ConfigurationError(
                f"SimulationResult.{missing} is missing: a rolling plant's ground series are {', '.join(GROUND_SERIES)}"
            )
        n = len(self.t)
        shapes = {"support_normal": (n, len(self.support_names)), "wheel_friction": (n, 2), "zmp_margin": (n,)}
        for name in GROUND_SERIES:
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shapes[name] or np.isnan(value).any():
                raise ConfigurationError(
                    f"SimulationResult.{name} has shape {value.shape} or NaN values; expected {shapes[name]}, no NaN"
                )
            setattr(self, name, value)

    @property
    def saturated_share(self) -> float | None:
        """The share of samples [-] at which the torque QP held a bound
        (None for a run without the QP)."""
        if self.qp_active is None or not len(self.t):
            return None
        return float(np.mean(np.any(self.qp_active != 0.0, axis=1)))

    def _check_plant_series(self) -> None:
        """The MuJoCo series are all there or none is, each of its width."""
        present = [name for name in PLANT_SERIES if getattr(self, name) is not None]
        if not present:
            if self.contact_names:
                raise ConfigurationError("SimulationResult.contact_names are given without contact_force")
            return
        if len(present) != len(PLANT_SERIES):
            missing = next(name for name in PLANT_SERIES if getattr(self, name) is None)
            raise ConfigurationError(
                f"SimulationResult.{missing} is missing: a MuJoCo run has {', '.join(PLANT_SERIES)}"
            )
        widths = {"base_pose": len(BASE_POSE_COLUMNS), "contact_force": len(self.contact_names)}
        widths["wheel_slip"] = len(WHEEL_SLIP_COLUMNS)
        for name in PLANT_SERIES:
            value = np.asarray(getattr(self, name), dtype=float)
            if value.ndim != 2 or value.shape != (len(self.t), widths[name]):
                raise ConfigurationError(
                    f"SimulationResult.{name} has shape {value.shape}; expected ({len(self.t)}, {widths[name]})"
                    + (" (one column per contact name)" if name == "contact_force" else "")
                )
            setattr(self, name, value)

    @property
    def plant(self) -> str:
        """Which plant ran: "mujoco" when the result has the MuJoCo series, else "pinocchio"."""
        return "pinocchio" if self.base_pose is None else "mujoco"

    # ---------------------------------------------------------------- metrics
    @property
    def ee_error(self) -> np.ndarray:
        """End-effector tracking error ee - ee_des (N, 3) in [m] (x, y, z)."""
        return self.ee - self.ee_des

    def window(self, start: float) -> np.ndarray:
        """Boolean mask of the samples with t >= start [s]."""
        return self.t >= start - 1e-12

    # -------------------------------------------------------------- save/load
    def save(self, path: str | Path) -> Path:
        """Save as a compressed .npz (written atomically); returns the path."""
        path = Path(path)
        arrays = {name: getattr(self, name) for name in SERIES}
        arrays.update(
            {
                name: getattr(self, name)
                for name in (*PLANT_SERIES, *QP_SERIES, *GROUND_SERIES)
                if getattr(self, name) is not None
            }
        )
        info = {
            "joint_names": list(self.joint_names),
            "backend": self.backend,
            "partial": self.partial,
            "message": self.message,
            "metadata": self.metadata,
        }
        if self.contact_names:
            info["contact_names"] = list(self.contact_names)
        if self.support_names:
            info["support_names"] = list(self.support_names)
        arrays["info_json"] = np.array(json.dumps(info, default=_json_default))

        def write(handle):
            np.savez_compressed(handle, **arrays)

        atomic_write(path, write, binary=True)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SimulationResult":
        """Load a result written by :meth:`save`.

        The file may come from someone else. Each array's ``.npy`` header
        (shape, dtype) is read from the archive without decompressing its
        data; arrays that do not hold numbers (Python objects above all,
        which are never unpickled) are refused, and the arrays' total size
        is checked against the memory budget
        (:func:`~mobman_pin.common.budget.check_memory`) and the header's against
        :data:`MAX_INFO_BYTES` before any array is read.

        Raises:
            FileKindError: The file does not exist, or is not a regular
                file (a FIFO, a folder: checked before it is opened).
            MobmanError: The file is not a result file: not an archive, damaged, a missing or non-numeric array,
                an unexpected header, arrays of inconsistent lengths, no
                samples, or a time axis that is not finite and increasing.
            MemoryBudgetError: Its declared arrays exceed the memory budget.
        """
        path = Path(path)
        try:
            with open_regular(path, "result file") as handle, zipfile.ZipFile(handle) as archive:
                members = _result_members(archive)
                _check_declared(path, archive, members)
                arrays = {name: _read_member(archive, member) for name, member in members.items()}
            info = json.loads(str(arrays.pop("info_json")))
        except MobmanError:
            raise
        except (OSError, KeyError, ValueError, EOFError, TypeError) as exc:
            raise MobmanError(f"{path} is not a mobman_pin result file: {exc}") from exc
        except Exception as exc:  # zipfile and numpy raise many kinds on a damaged archive
            raise MobmanError(f"{path} is not a mobman_pin result file ({type(exc).__name__}: {exc})") from exc
        _check_header(path, info)
        fields: dict[str, Any] = {**arrays, **info}
        try:
            result = cls(**fields)
        except (TypeError, ValueError, MobmanError) as exc:
            raise MobmanError(f"{path} is not a mobman_pin result file: {exc}") from exc
        _check_time(path, result.t)
        if result.joint_names and len(result.joint_names) != result.tau.shape[1]:
            raise MobmanError(
                f"{path} is not a mobman_pin result file: {len(result.joint_names)} joint names for "
                f"{result.tau.shape[1]} torque columns"
            )
        return result

    def to_csv(self, path: str | Path) -> Path:
        """Write the main signals as CSV (atomically): t, ee, ee_des, tau, d,
        d_hat; a MuJoCo run's also base_x ... base_yaw, ``contact_NAME`` and
        ``slip_WHEEL_DIRECTION``; a rolling plant's ``normal_SUPPORT``,
        ``mu_needed_WHEEL`` and ``zmp_margin``. Numbers are written with 9 significant
        digits; the header names joints and contacts from the URDF, quoted
        per RFC 4180 and never read as a formula
        (:func:`~mobman_pin.results.tables.write_csv`)."""
        names = list(self.joint_names) or [f"j{i}" for i in range(self.tau.shape[1])]
        columns = [("t", self.t[:, None])]
        for label, series in (("ee", self.ee), ("ee_des", self.ee_des)):
            columns += [(f"{label}_{axis}", series[:, i : i + 1]) for i, axis in enumerate("xyz"[: series.shape[1]])]
        for label, series in (("tau", self.tau), ("d", self.d), ("d_hat", self.d_hat)):
            columns += [(f"{label}_{n}", series[:, i : i + 1]) for i, n in enumerate(names)]
        if self.base_pose is not None and self.contact_force is not None and self.wheel_slip is not None:
            for label, series, labels in (
                ("base", self.base_pose, BASE_POSE_COLUMNS),
                ("contact", self.contact_force, self.contact_names),
                ("slip", self.wheel_slip, WHEEL_SLIP_COLUMNS),
            ):
                columns += [(f"{label}_{n}", series[:, i : i + 1]) for i, n in enumerate(labels)]
        if self.support_normal is not None and self.wheel_friction is not None and self.zmp_margin is not None:
            columns += [(f"normal_{n}", self.support_normal[:, i : i + 1]) for i, n in enumerate(self.support_names)]
            columns += [(f"mu_needed_{w}", self.wheel_friction[:, i : i + 1]) for i, w in enumerate(("right", "left"))]
            columns.append(("zmp_margin", self.zmp_margin[:, None]))
        table = np.hstack([c for _, c in columns])

        def write(handle):
            write_csv(handle, [label for label, _ in columns], table)

        atomic_write(Path(path), write, binary=False)
        return Path(path)

    @property
    def status(self) -> str:
        """How the run ended: one of :data:`STATUSES`."""
        return self.verdict()[0]

    @property
    def status_reason(self) -> str:
        """Why, in one line ("" for a run completed in health)."""
        return self.verdict()[1]

    def verdict(self) -> tuple[str, str]:
        """(status, reason): "interrupted" or "diverged" for a run that stopped
        (its message), "degraded" for a completed run beyond a limit of its
        health (:mod:`mobman_pin.results.health`: the limits it is beyond),
        "completed" otherwise. A loaded result reads its health's reasons
        from ``metadata["health"]``."""
        if self.partial:
            return ("interrupted" if self.message.startswith("interrupted") else "diverged"), self.message
        if self.health is not None:
            reasons = list(self.health.reasons)
        else:
            stored = self.metadata.get("health") if isinstance(self.metadata, dict) else None
            reasons = [str(r) for r in stored.get("reasons", [])] if isinstance(stored, dict) else []
        return ("degraded", "; ".join(reasons)) if reasons else ("completed", "")

    def __len__(self) -> int:
        return len(self.t)


#: Largest ``info_json`` member of a result file [bytes]: its header
#: (joint names, resolved scenario, metrics, versions) takes kilobytes.
MAX_INFO_BYTES: int = 2**20

_NPY_HEADERS = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}


def _result_members(archive: zipfile.ZipFile) -> dict[str, str]:
    """The archive member of each array a result holds, by array name; the
    required ones must be there (KeyError otherwise)."""
    present = set(archive.namelist())
    members = {}
    for name in (*_SERIES, *_OPTIONAL, *PLANT_SERIES, *QP_SERIES, *GROUND_SERIES, "info_json"):
        member = f"{name}.npy"
        if member in present:
            members[name] = member
        elif name in _SERIES or name == "info_json":
            raise KeyError(f"{name} is not in the file")
    return members


def _declared(archive: zipfile.ZipFile, member: str) -> tuple[tuple[int, ...], np.dtype]:
    """(shape, dtype) from a member's ``.npy`` header, its data left unread."""
    with archive.open(member) as stream:
        version = np.lib.format.read_magic(stream)
        if version not in _NPY_HEADERS:
            raise ValueError(f"{member} has .npy format version {version}, expected 1.0 or 2.0")
        shape, _, dtype = _NPY_HEADERS[version](stream)
    return shape, dtype


def _check_declared(path: Path, archive: zipfile.ZipFile, members: dict[str, str]) -> None:
    """Refuse, before any data is read, members of the wrong kind
    (:func:`_check_kind`) and declared sizes the memory budget cannot take
    (with the float64 copy of each series that is not float64 already)."""
    needed = 0
    for name, member in members.items():
        shape, dtype = _declared(archive, member)
        _check_kind(path, name, shape, dtype)
        count = math.prod(shape)
        needed += count * dtype.itemsize + (0 if dtype == np.float64 else 8 * count)
    check_memory(
        f"loading {path}",
        needed,
        "if the file is genuine, load it where more memory is free or raise the budget; "
        "a damaged or hostile file declares such sizes",
    )


def _check_kind(path: Path, name: str, shape: tuple[int, ...], dtype: np.dtype) -> None:
    """A series holds numbers; ``info_json`` is one text of at most :data:`MAX_INFO_BYTES`."""
    if name != "info_json":
        if dtype.kind not in "biuf":
            raise MobmanError(
                f"{path} is not a mobman_pin result file: {name} holds {dtype} "
                f"({'Python objects, never unpickled' if dtype.hasobject else 'not numbers'})"
            )
    elif dtype.kind != "U" or shape != ():
        raise MobmanError(f"{path} is not a mobman_pin result file: its header is {dtype} {shape}, not text")
    elif dtype.itemsize > MAX_INFO_BYTES:
        raise MobmanError(
            f"{path} is not a mobman_pin result file: its header declares "
            f"{dtype.itemsize} bytes, more than the {MAX_INFO_BYTES} a result's header takes"
        )


def _read_member(archive: zipfile.ZipFile, member: str) -> np.ndarray:
    with archive.open(member) as stream:
        return np.lib.format.read_array(stream, allow_pickle=False)


#: The header of a saved result: each key and the type its value must have.
_HEADER: dict[str, type] = {
    "joint_names": list,
    "backend": str,
    "partial": bool,
    "message": str,
    "metadata": dict,
    "contact_names": list,
    "support_names": list,
}


def _check_header(path: Path, info) -> None:
    """A result file's header (``info_json``) holds only :data:`_HEADER`'s
    keys, each of its type; joint names are strings; the backend is one of
    the two loops."""
    if not isinstance(info, dict) or set(info) - set(_HEADER):
        raise MobmanError(f"{path} is not a mobman_pin result file: unexpected header {info!r:.80}")
    for key, kind in _HEADER.items():
        if key in info and not isinstance(info[key], kind):
            raise MobmanError(
                f"{path} is not a mobman_pin result file: its header's {key} = {info[key]!r:.60} "
                f"is not a {kind.__name__}"
            )
    for key in ("joint_names", "contact_names", "support_names"):
        if not all(isinstance(name, str) for name in info.get(key, [])):
            raise MobmanError(
                f"{path} is not a mobman_pin result file: its {key.replace('_', ' ')} are not all strings"
            )
    if info.get("backend", "python") not in LOOPS:
        raise MobmanError(
            f"{path} is not a mobman_pin result file: backend {info['backend']!r:.40} is neither of {', '.join(LOOPS)}"
        )


def _check_time(path: Path, t: np.ndarray) -> None:
    """A result has samples, at finite and strictly increasing times."""
    if len(t) == 0:
        raise MobmanError(f"{path} holds no samples (a run stopped before its first): nothing to show or measure")
    if not np.all(np.isfinite(t)):
        i = int(np.argmin(np.isfinite(t)))
        raise MobmanError(f"{path} is not a mobman_pin result file: t[{i}] = {t[i]}: time must be finite")
    steps = np.diff(t) <= 0.0
    if steps.any():
        i = int(np.argmax(steps)) + 1
        raise MobmanError(
            f"{path} is not a mobman_pin result file: time must increase from sample to sample; "
            f"t[{i}] = {t[i]:g} after t[{i - 1}] = {t[i - 1]:g}"
        )


def atomic_write(path: Path, write: Callable, binary: bool) -> None:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename.

    The file appears whole or not at all: on any failure (a full disk, an
    interrupt) the temporary file is removed and ``path`` is left as it was.

    Raises:
        FileKindError: Something that is not a regular file stands at
            ``path`` (a FIFO, a device, a folder): it is left as it is.
        MobmanError: The folder cannot be written, or the write failed
            (the message names the file and the cause).
    """
    path = check_target(path, "output file")  # a FIFO, a device or a folder there is someone's
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise MobmanError(f"cannot write to {path.parent}: {exc.strerror or exc}") from exc
    try:
        with os.fdopen(fd, "wb" if binary else "w") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise MobmanError(f"cannot write {path}: {exc.strerror or exc}; nothing was written") from exc
    except BaseException:
        _remove(tmp)
        raise


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass


def check_writable(folder: str | Path) -> Path:
    """Create ``folder`` if needed and check that a file can be written in it,
    before any long computation whose results would go there.

    Raises:
        FileKindError: Something that is not a folder is there (a file, a FIFO).
        MobmanError: It cannot be created or written (the cause named).
    """
    folder = check_folder(folder, "output folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".mobman_write_check.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise MobmanError(f"cannot write to {folder}: {exc.strerror or exc}") from exc
    return folder


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_json(path: str | Path, payload) -> None:
    """Write ``payload`` as indented JSON, atomically."""

    def write(handle):
        json.dump(payload, handle, indent=2, default=_json_default)
        handle.write("\n")

    atomic_write(Path(path), write, binary=False)


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")
