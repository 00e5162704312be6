"""ROS 2 bags (rosbag2, MCAP storage) without ROS: a checked chain out, a recorded nav_msgs/Path in.

Nav2 users record and replay bags, and RViz and Foxglove open them. With the
pure-Python ``rosbags`` package (the ``ros`` extra) this module

* writes a bag of a chain along its path (:func:`write_bag`), in the map frame:
  the tractor's path as ``nav_msgs/msg/Path`` on ``<prefix>/plan``, one
  ``nav_msgs/msg/Path`` per unit on ``<prefix>/units/<unit>`` (``tractor``,
  ``trailer_1``, ...), and the unit footprints along the path as
  ``visualization_msgs/msg/MarkerArray`` on ``<prefix>/footprints`` (one closed
  ``LINE_STRIP`` per unit and sampled node, namespaced by unit);
* reads a ``nav_msgs/msg/Path`` back from a recorded bag (:func:`read_bag_path`,
  :func:`read_bag_message`), a rosbag2 folder or a single ``.mcap`` or ``.db3``
  file, for example the ``/plan`` topic Nav2's planner server publishes, as a
  :class:`planner.model.path.SampledPath` for :func:`planner.check.verification.verify`.

Stamps: every message is logged at the bag's start time ``stamp_ns``; each
pose of a path is stamped ``stamp_ns + t`` where ``t`` is the planned time of
arrival at that node when a speed profile is given, else ``stamp_ns`` (so the
poses read as one plan). The bag's metadata carries the provenance (versions,
seed, configuration, run id) as ``custom_data["trailer_planner.provenance"]``.

A bag is a folder (``metadata.yaml`` and the ``.mcap`` file). It is written
into a temporary folder beside the target and renamed into place, so no reader
ever sees half a bag; an existing bag at the target is replaced only then
(:meth:`planner.core.files.OutputSet.add_folder`, which the commands use too).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.chain.interunit import unit_corners
from planner.chain.kinematics import ChainTrajectory
from planner.core.files import OutputSet, new_run_id
from planner.errors import InputError, OptionalDependencyError, PathError
from planner.model.path import SampledPath
from planner.model.vehicle import Vehicle

from .navpath import path_from_nav

__all__ = ["PROVENANCE_KEY", "STORAGE_FILE", "BagPath", "bag_writer", "read_bag_message", "read_bag_path", "unit_topic",
           "write_bag"]

#: The bag metadata's custom_data key that holds the provenance, as compact JSON.
PROVENANCE_KEY = "trailer_planner.provenance"
#: The bag's one storage file, beside its metadata.yaml.
STORAGE_FILE = "trailer_planner_0.mcap"
# storage files read on their own, without a rosbag2 folder's metadata.yaml (rosbags reads their own index)
_STORAGE_FILES = (".mcap", ".db3")

_PATH = "nav_msgs/msg/Path"
_MARKERS = "visualization_msgs/msg/MarkerArray"
_LINE_STRIP = 4  # visualization_msgs/Marker.LINE_STRIP
_ADD = 0  # visualization_msgs/Marker.ADD
_COLOURS = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16), (0.58, 0.4, 0.74),
            (0.55, 0.34, 0.29))


def _rosbags():
    try:
        from rosbags.rosbag2 import Reader, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:  # an optional extra
        raise OptionalDependencyError("rosbags", "ROS 2 bags (pip install 'trailer-planner[ros]')") from exc
    return Reader, Writer, StoragePlugin, get_typestore(Stores.ROS2_HUMBLE)


def unit_topic(prefix: str, name: str) -> str:
    """The topic of one unit's path: ``<prefix>/units/<name>`` with spaces as underscores."""
    return f"{prefix}/units/{name.replace(' ', '_')}"


def _stamp(types, ns: int):
    make = types.types  # the message classes, by ROS name
    return make["builtin_interfaces/msg/Time"](sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _path_message(types, poses: np.ndarray, stamps_ns: np.ndarray, frame_id: str, header_ns: int):
    make = types.types  # the message classes, by ROS name
    out = []  # geometry_msgs/PoseStamped, one per node
    for (x, y, yaw), ns in zip(poses, stamps_ns):
        pose = make["geometry_msgs/msg/Pose"](
            position=make["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0),
            orientation=make["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(0.5 * yaw),
                                                             w=math.cos(0.5 * yaw)))
        out.append(make["geometry_msgs/msg/PoseStamped"](
            header=make["std_msgs/msg/Header"](stamp=_stamp(types, int(ns)), frame_id=frame_id), pose=pose))
    return make["nav_msgs/msg/Path"](header=make["std_msgs/msg/Header"](stamp=_stamp(types, header_ns),
                                                                         frame_id=frame_id), poses=out)


def _footprints(types, vehicle: Vehicle, poses: np.ndarray, frame_id: str, ns: int):
    make = types.types  # the message classes, by ROS name
    corners = unit_corners(vehicle, poses)  # (K, units, 4, 2)
    names = vehicle.unit_names
    markers = []
    for k in range(corners.shape[0]):
        for u, name in enumerate(names):
            ring = np.vstack([corners[k, u], corners[k, u, :1]])
            r, g, b = _COLOURS[u % len(_COLOURS)]
            markers.append(make["visualization_msgs/msg/Marker"](
                header=make["std_msgs/msg/Header"](stamp=_stamp(types, ns), frame_id=frame_id),
                ns=name.replace(" ", "_"), id=k, type=_LINE_STRIP, action=_ADD,
                pose=make["geometry_msgs/msg/Pose"](
                    position=make["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                    orientation=make["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)),
                scale=make["geometry_msgs/msg/Vector3"](x=0.03, y=0.0, z=0.0),
                color=make["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=0.8),
                lifetime=make["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
                points=[make["geometry_msgs/msg/Point"](x=float(px), y=float(py), z=0.0) for px, py in ring],
                colors=[], texture_resource="", texture=make["sensor_msgs/msg/CompressedImage"](
                    header=make["std_msgs/msg/Header"](stamp=_stamp(types, 0), frame_id=""), format="",
                    data=np.zeros(0, np.uint8)),
                uv_coordinates=[], text="", mesh_resource="",
                mesh_file=make["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
                mesh_use_embedded_materials=False))
    return make["visualization_msgs/msg/MarkerArray"](markers=markers)


def _every(s: np.ndarray, spacing: float) -> np.ndarray:
    """Node indices about ``spacing`` m of arc apart (the first node at or past each multiple), and the last."""
    marks = np.searchsorted(s, s[0] + spacing * np.arange(int((s[-1] - s[0]) // spacing) + 1))
    return np.unique(np.append(marks, len(s) - 1))


def write_bag(path: str | os.PathLike, vehicle: Vehicle, trajectory: ChainTrajectory, *,
              time: np.ndarray | None = None, frame_id: str = "map", prefix: str = "/trailer_planner",
              stamp_ns: int = 0, footprint_spacing: float = 1.0, provenance: dict | None = None) -> Path:
    """Write the chain along its path as a rosbag2 folder with MCAP storage, replacing an earlier bag there.

    Written into a temporary folder beside ``path`` and renamed into place
    (:meth:`planner.core.files.OutputSet.add_folder`), so no reader sees half a bag.

    Parameters
    ----------
    path : path-like
        The bag folder to create (replaced if it is a bag already).
    vehicle : Vehicle
        The chain (its bodies give the footprints).
    trajectory : ChainTrajectory
        Every unit's poses along the path (``VerificationReport.trajectory``).
    time : ndarray, shape (N,), optional
        Planned time (s) at each node (``Trajectory.time``); stamps the poses.
    frame_id : str
        The map's frame, written into every header.
    prefix : str
        Topic prefix (``<prefix>/plan``, ``<prefix>/units/...``, ``<prefix>/footprints``).
    stamp_ns : int
        The bag's start time and every header's stamp (ns since the epoch; 0 by default,
        which tf2 reads as "latest").
    footprint_spacing : float
        Arc length (m) between the footprints drawn (first and last node always).
    provenance : dict, optional
        Written into the metadata's ``custom_data`` under :data:`PROVENANCE_KEY`.

    Returns
    -------
    Path
        ``path``.
    """

    target = Path(path)
    if target.exists() and not (target / "metadata.yaml").is_file():
        raise InputError("path", str(target), "exists and is not a rosbag2 folder; not replacing it")
    write = bag_writer(vehicle, trajectory, time=time, frame_id=frame_id, prefix=prefix, stamp_ns=stamp_ns,
                       footprint_spacing=footprint_spacing, provenance=provenance)
    try:
        with OutputSet(new_run_id()) as outputs:
            outputs.add_folder(target, write)
            outputs.publish()
    except OSError as exc:
        raise InputError("path", str(target), f"cannot write the bag ({exc.strerror or exc})") from None
    return target


def bag_writer(vehicle: Vehicle, trajectory: ChainTrajectory, *, time: np.ndarray | None = None,
               frame_id: str = "map", prefix: str = "/trailer_planner", stamp_ns: int = 0,
               footprint_spacing: float = 1.0, provenance: dict | None = None):
    """Check the arguments of :func:`write_bag` now; return ``write(folder)`` that creates the bag at a new path.

    For a command's :class:`planner.core.files.OutputSet` (``outputs.add_folder(path, bag_writer(...))``), so
    that a bag is published with the run's other files.
    """
    _, Writer, StoragePlugin, types = _rosbags()
    if not isinstance(frame_id, str) or not frame_id:
        raise InputError("frame_id", frame_id, "must be a non-empty string")
    if not isinstance(prefix, str) or not prefix.startswith("/") or prefix.endswith("/"):
        raise InputError("prefix", prefix, "must be a topic prefix like /trailer_planner")
    if not (isinstance(footprint_spacing, (int, float)) and math.isfinite(footprint_spacing)
            and footprint_spacing > 0):
        raise InputError("footprint_spacing", footprint_spacing, "must be a positive number of metres")
    if not isinstance(stamp_ns, int) or isinstance(stamp_ns, bool) or not 0 <= stamp_ns < 2**63:
        raise InputError("stamp_ns", stamp_ns, "must be an integer number of nanoseconds >= 0")
    if not isinstance(trajectory, ChainTrajectory):
        raise InputError("trajectory", type(trajectory).__name__, "must be a ChainTrajectory")
    n_nodes = len(trajectory.s)
    offsets = np.zeros(n_nodes) if time is None else np.asarray(time, float)
    if offsets.shape != (n_nodes,) or not np.all(np.isfinite(offsets)):
        raise InputError("time", f"array of shape {offsets.shape}", f"must hold {n_nodes} finite times (s)")
    stamps = stamp_ns + np.rint(offsets * 1e9).astype(np.int64)

    def write(folder: Path) -> None:
        writer = Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP)
        if provenance is not None:
            writer.set_custom_data(PROVENANCE_KEY, json.dumps(provenance, separators=(",", ":"), default=str))
        with writer:
            plan = writer.add_connection(f"{prefix}/plan", _PATH, typestore=types)
            units = [writer.add_connection(unit_topic(prefix, name), _PATH, typestore=types)
                     for name in vehicle.unit_names]
            feet = writer.add_connection(f"{prefix}/footprints", _MARKERS, typestore=types)
            poses = trajectory.poses
            writer.write(plan, stamp_ns, types.serialize_cdr(
                _path_message(types, poses[:, 0], stamps, frame_id, stamp_ns), _PATH))
            for u, conn in enumerate(units):
                writer.write(conn, stamp_ns, types.serialize_cdr(
                    _path_message(types, poses[:, u], stamps, frame_id, stamp_ns), _PATH))
            picked = _every(np.asarray(trajectory.s), float(footprint_spacing))
            writer.write(feet, stamp_ns, types.serialize_cdr(
                _footprints(types, vehicle, poses[picked], frame_id, stamp_ns), _MARKERS))
        # rosbags names the storage file after the folder, which is still the staged (hidden, temporary) name
        # here: give it the bag's own name, as the metadata lists it
        [staged] = folder.glob("*.mcap")
        staged.rename(folder / STORAGE_FILE)
        meta = folder / "metadata.yaml"
        meta.write_text(meta.read_text(encoding="utf-8").replace(staged.name, STORAGE_FILE), encoding="utf-8")

    return write


def _as_mapping(msg) -> dict[str, Any]:
    """A deserialised nav_msgs/Path as the mapping :func:`planner.io.navpath.path_from_nav` reads."""
    def stamp(h):
        return {"sec": int(h.stamp.sec), "nanosec": int(h.stamp.nanosec)}

    return {
        "header": {"stamp": stamp(msg.header), "frame_id": msg.header.frame_id},
        "poses": [{"header": {"stamp": stamp(p.header), "frame_id": p.header.frame_id},
                   "pose": {"position": {"x": p.pose.position.x, "y": p.pose.position.y, "z": p.pose.position.z},
                            "orientation": {"x": p.pose.orientation.x, "y": p.pose.orientation.y,
                                            "z": p.pose.orientation.z, "w": p.pose.orientation.w}}}
                  for p in msg.poses],
    }


@dataclass(frozen=True)
class BagPath:
    """One ``nav_msgs/msg/Path`` read from a bag, and which of the topic's messages it was.

    Attributes
    ----------
    path : SampledPath
        The message as :func:`planner.io.navpath.path_from_nav` derives it.
    topic : str
        The topic it was read from.
    index : int
        Its place among the topic's messages in log order, 0-based (a negative
        request resolved: -1 is ``count - 1``).
    count : int
        How many messages the topic has in the bag.
    log_time_ns : int
        The time the bag logged it (ns since the epoch).
    """

    path: SampledPath
    topic: str
    index: int
    count: int
    log_time_ns: int

    def describe(self) -> str:
        """One line for a person, e.g. ``message 3 of 5 on /plan (0-based index 2)``."""
        return f"message {self.index + 1} of {self.count} on {self.topic} (0-based index {self.index})"


def _storage(path: str | os.PathLike, reader) -> Path:
    """The bag to open: a rosbag2 folder, or one MCAP (``.mcap``) or SQLite (``.db3``) storage file on its own.

    ``reader`` is rosbags' ``Reader``: from rosbags 0.11 it opens a storage file by its suffix; an older
    one reads folders only, which is said instead of a reader error about a missing metadata.yaml.
    """
    target = Path(path)
    if target.name == "metadata.yaml":
        target = target.parent
    if target.is_dir():
        if not (target / "metadata.yaml").is_file():
            raise PathError("bag", str(path), "is not a rosbag2 folder (no metadata.yaml) nor an .mcap or .db3 file")
        return target
    if target.suffix not in _STORAGE_FILES:
        raise PathError("bag", str(path), "is not a rosbag2 folder, an .mcap or a .db3 file")
    if not target.is_file():
        raise PathError("bag", str(path), "does not exist")
    if target.suffix not in getattr(reader, "STORAGE_PLUGINS", {}):
        raise PathError("bag", str(path), "is one storage file: reading it alone needs rosbags >= 0.11 "
                        "(pip install -U rosbags); give its rosbag2 folder instead")
    return target


def read_bag_message(path: str | os.PathLike, topic: str = "/plan", index: int = 0,
                     frame_id: str | None = "map") -> BagPath:
    """A ``nav_msgs/msg/Path`` from a recorded bag, with which message of how many on its topic it is.

    The bag is a rosbag2 folder (``metadata.yaml`` beside MCAP or SQLite storage)
    or one storage file on its own (``.mcap`` as ``ros2 bag record`` writes it
    by default, or ``.db3``): rosbags' :class:`rosbags.rosbag2.Reader` reads
    the file's own index and schemas, so no metadata need be written for it.

    Parameters
    ----------
    path : path-like
        The bag folder (or its ``metadata.yaml``), or an ``.mcap`` or ``.db3`` file.
    topic : str
        The topic to read, e.g. ``/plan`` (Nav2's planner output).
    index : int
        Which message on that topic, in log order, 0-based: 0 is the first;
        a negative index counts from the end (-1: the last, Nav2's latest plan).
    frame_id : str or None
        The map's frame: a path or pose in another frame is refused, as
        :func:`planner.io.navpath.path_from_nav` explains; ``None`` accepts any.

    Returns
    -------
    BagPath
        The path, its resolved 0-based index, the topic's message count and the log time.

    Raises
    ------
    PathError
        The bag cannot be read, has no such topic (the message names the topics it has),
        the topic is not a nav_msgs/msg/Path, or has no message at ``index``.
    """

    Reader, _, _, types = _rosbags()
    if not isinstance(index, int) or isinstance(index, bool):
        raise InputError("index", index, "must be an integer (0 the first message, -1 the last)")
    storage = _storage(path, Reader)
    try:
        with Reader(storage) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                have = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
                raise PathError("topic", topic, f"is not in the bag (its topics: {have})", str(storage))
            wrong = [c.msgtype for c in connections if c.msgtype != _PATH]
            if wrong:
                raise PathError("topic", topic, f"carries {wrong[0]}, not {_PATH}", str(storage))
            count = sum(int(c.msgcount) for c in connections)
            wanted = index + count if index < 0 else index
            if not 0 <= wanted < count:
                have = (f"has {count} message(s): give -{count} to {count - 1}" if count
                        else "has no message")
                raise PathError("index", index, f"the topic {topic} {have}", str(storage))
            for k, (conn, log_ns, raw) in enumerate(reader.messages(connections=connections)):
                if k == wanted:
                    msg = types.deserialize_cdr(raw, conn.msgtype)
                    found = path_from_nav(_as_mapping(msg), source=f"{storage}:{topic}[{wanted}]",
                                          frame_id=frame_id)
                    return BagPath(found, topic, wanted, count, int(log_ns))
    except PathError:
        raise
    except Exception as exc:  # rosbags' own errors: a damaged or unsupported bag
        raise PathError("bag", str(storage), f"cannot be read ({type(exc).__name__}: {exc})") from None
    # the index said more messages than the storage yielded: a bag cut short while recording
    raise PathError("index", index, f"the topic {topic} lists {count} message(s) but fewer could be read",
                    str(storage))


def read_bag_path(path: str | os.PathLike, topic: str = "/plan", index: int = 0,
                  frame_id: str | None = "map") -> SampledPath:
    """A ``nav_msgs/msg/Path`` from a recorded rosbag2 (folder, ``.mcap`` or ``.db3``) as a sampled path.

    :func:`read_bag_message` without the message's place: see it for the bags read.

    Parameters
    ----------
    path : path-like
        The bag folder (or its ``metadata.yaml``), or an ``.mcap`` or ``.db3`` file.
    topic : str
        The topic to read, e.g. ``/plan`` (Nav2's planner output).
    index : int
        Which message on that topic, in log order, 0-based (0: the first; -1: the last).
    frame_id : str or None
        The map's frame: a path or pose in another frame is refused, as
        :func:`planner.io.navpath.path_from_nav` explains; ``None`` accepts any.

    Returns
    -------
    SampledPath
        As :func:`planner.io.navpath.path_from_nav` derives it from the message.

    Raises
    ------
    PathError
        The bag cannot be read, has no such topic (the message names the topics it has),
        the topic is not a nav_msgs/msg/Path, or has no message at ``index``.
    """
    return read_bag_message(path, topic, index, frame_id).path
