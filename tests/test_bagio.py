"""ROS 2 bags: a chain written as rosbag2 (MCAP) and read back with rosbags itself; a recorded Path verified."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # the test extra installs rosbags
from rosbags.typesys import Stores, get_typestore

from planner.chain.trajectory import speed_profile
from planner.check.verification import verify
from planner.errors import InputError, PathError
from planner.io.bagio import PROVENANCE_KEY, read_bag_message, read_bag_path, unit_topic, write_bag
from planner.io.navpath import nav_path_dict
from planner.model.grid import OccupancyGrid
from planner.model.path import Pose, Segment, TractorPath
from planner.model.vehicle import load_vehicle

TYPES = get_typestore(Stores.ROS2_HUMBLE)
MSG = TYPES.types


@pytest.fixture(scope="module")
def checked():
    grid = OccupancyGrid(np.zeros((300, 500), np.int8), 0.1)
    vehicle = load_vehicle("semitrailer")
    path = TractorPath(Pose(20.0, 12.0, 0.0), (Segment(0.0, 1, 6.0), Segment(0.08, 1, 8.0), Segment(0.0, 1, 3.0)))
    report = verify(vehicle, grid, path)
    assert report.passed
    return vehicle, path, report


def _messages(folder):
    with Reader(folder) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        msgs = {c.topic: TYPES.deserialize_cdr(raw, c.msgtype)
                for c, _, raw in reader.messages()}
    # the metadata as ros2 bag info reads it
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return types, msgs, meta, meta["storage_identifier"]


def test_a_bag_holds_the_tractor_every_unit_and_their_footprints(checked, tmp_path):
    vehicle, path, report = checked
    traj = speed_profile(report.trajectory)
    stamp = 1_700_000_000_123_456_789
    out = write_bag(tmp_path / "plan_bag", vehicle, report.trajectory, time=traj.time, frame_id="map",
                    stamp_ns=stamp, provenance={"run_id": "abc", "config": {"seed": 3}})
    types, msgs, meta, storage = _messages(out)
    assert storage == "mcap"
    assert sorted(p.name for p in out.iterdir()) == ["metadata.yaml", "trailer_planner_0.mcap"]
    assert meta["relative_file_paths"] == ["trailer_planner_0.mcap"]
    assert json.loads(meta["custom_data"][PROVENANCE_KEY]) == {"run_id": "abc", "config": {"seed": 3}}
    unit_topics = [unit_topic("/trailer_planner", n) for n in vehicle.unit_names]
    assert unit_topics == ["/trailer_planner/units/tractor", "/trailer_planner/units/trailer_1"]
    assert types == {"/trailer_planner/plan": "nav_msgs/msg/Path", **{t: "nav_msgs/msg/Path" for t in unit_topics},
                     "/trailer_planner/footprints": "visualization_msgs/msg/MarkerArray"}
    poses = report.trajectory.poses
    for u, topic in enumerate(["/trailer_planner/plan", *unit_topics]):
        msg = msgs[topic]
        unit = 0 if u == 0 else u - 1
        assert msg.header.frame_id == "map" and len(msg.poses) == len(poses)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp, 10**9)
        xy = np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses])
        yaw = np.array([2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for p in msg.poses])
        assert np.allclose(xy, poses[:, unit, :2], atol=1e-12, rtol=0)
        assert np.allclose(np.angle(np.exp(1j * (yaw - poses[:, unit, 2]))), 0.0, atol=1e-12)
        # each pose is stamped with its planned arrival: monotonic, the last at the trajectory's end
        ns = np.array([p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in msg.poses], dtype=np.int64)
        assert np.all(np.diff(ns) >= 0) and ns[0] == stamp
        assert (ns[-1] - stamp) * 1e-9 == pytest.approx(traj.time[-1], abs=1e-9)
        assert {p.header.frame_id for p in msg.poses} == {"map"}
    markers = msgs["/trailer_planner/footprints"].markers
    assert {m.ns for m in markers} == {"tractor", "trailer_1"}
    assert all(m.type == 4 and len(m.points) == 5 and m.header.frame_id == "map" for m in markers)
    # one footprint per unit about every metre of the 17 m path, first and last node included
    assert 17 <= len(markers) // 2 <= 19


def test_a_bag_read_back_verifies_like_its_path(checked, tmp_path):
    vehicle, path, report = checked
    out = write_bag(tmp_path / "b", vehicle, report.trajectory)
    back = read_bag_path(out, topic="/trailer_planner/plan")
    assert back.length == pytest.approx(path.length, abs=1e-3)
    again = verify(vehicle, OccupancyGrid(np.zeros((300, 500), np.int8), 0.1), back)
    assert again.passed


def _record_nav2(folder, paths_and_steps, storage=StoragePlugin.SQLITE3, version=8):
    """A bag as `ros2 bag record /plan` writes it: /plan messages (one per (path, step)) beside another topic."""
    with Writer(folder, version=version, storage_plugin=storage) as writer:
        conn = writer.add_connection("/plan", "nav_msgs/msg/Path", typestore=TYPES)
        other = writer.add_connection("/odom_like", "std_msgs/msg/String", typestore=TYPES)
        writer.write(other, 5, TYPES.serialize_cdr(MSG["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
        for k, (path, step) in enumerate(paths_and_steps):
            d = nav_path_dict(path, step=step, frame_id="map")
            msg = MSG["nav_msgs/msg/Path"](
                header=MSG["std_msgs/msg/Header"](stamp=MSG["builtin_interfaces/msg/Time"](sec=k, nanosec=0),
                                                   frame_id="map"),
                poses=[MSG["geometry_msgs/msg/PoseStamped"](
                    header=MSG["std_msgs/msg/Header"](stamp=MSG["builtin_interfaces/msg/Time"](sec=k, nanosec=0),
                                                       frame_id="map"),
                    pose=MSG["geometry_msgs/msg/Pose"](
                        position=MSG["geometry_msgs/msg/Point"](**p["pose"]["position"]),
                        orientation=MSG["geometry_msgs/msg/Quaternion"](**p["pose"]["orientation"])))
                    for p in d["poses"]])
            writer.write(conn, 10 + k, TYPES.serialize_cdr(msg, "nav_msgs/msg/Path"))
    return folder


def test_a_nav2_plan_recorded_in_a_bag_is_read_from_its_topic(tmp_path):
    """A bag as `ros2 bag record /plan` writes it (SQLite storage here), read by topic and index."""
    path = TractorPath(Pose(1.0, 2.0, 0.3), (Segment(0.0, 1, 2.0), Segment(0.2, 1, 2.0)))
    folder = _record_nav2(tmp_path / "nav2", [(path, 0.5), (path, 0.1)])
    first, second = read_bag_path(folder, "/plan"), read_bag_path(folder / "metadata.yaml", "/plan", index=1)
    assert len(first.s) == 9 and len(second.s) == 41
    assert first.length == pytest.approx(4.0, abs=2e-3) and second.length == pytest.approx(4.0, abs=1e-4)
    with pytest.raises(PathError, match=r"topic = '/nope': is not in the bag \(its topics: /odom_like, /plan\)"):
        read_bag_path(folder, "/nope")
    with pytest.raises(PathError, match="carries std_msgs/msg/String"):
        read_bag_path(folder, "/odom_like")
    with pytest.raises(PathError, match=r"has 2 message\(s\): give -2 to 1"):
        read_bag_path(folder, "/plan", index=2)
    with pytest.raises(PathError, match=r"has 2 message\(s\)"):
        read_bag_path(folder, "/plan", index=-3)
    # negative counts from the end: -1 is the last message, -2 the first of two
    assert len(read_bag_path(folder, "/plan", index=-1).s) == 41 and len(read_bag_path(folder, "/plan", -2).s) == 9
    last = read_bag_message(folder, "/plan", -1)
    assert (last.index, last.count, last.log_time_ns, last.topic) == (1, 2, 11, "/plan")
    assert last.describe() == "message 2 of 2 on /plan (0-based index 1)"
    with pytest.raises(PathError, match="odom"):  # a plan in the map frame is not one in odom
        read_bag_path(folder, "/plan", frame_id="odom")


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3], ids=["mcap", "db3"])
def test_a_single_storage_file_is_a_bag_too(tmp_path, storage):
    """`--bag FILE`: the .mcap (or .db3) file alone, without its folder's metadata.yaml, as a bag is often shared."""
    short = TractorPath(Pose(1.0, 2.0, 0.3), (Segment(0.0, 1, 2.0), Segment(0.2, 1, 2.0)))
    long = TractorPath(Pose(1.0, 2.0, 0.3), (Segment(0.0, 1, 5.0),))
    folder = _record_nav2(tmp_path / "rec", [(short, 0.5), (long, 0.5), (short, 0.1)], storage=storage, version=9)
    [storage_file] = [p for p in folder.iterdir() if p.suffix in (".mcap", ".db3")]
    alone = tmp_path / f"plan{storage_file.suffix}"
    storage_file.rename(alone)  # the file on its own: no metadata.yaml anywhere near it
    first, middle, last = (read_bag_message(alone, "/plan", k) for k in (0, 1, -1))
    assert [m.index for m in (first, middle, last)] == [0, 1, 2] and {m.count for m in (first, middle, last)} == {3}
    assert first.path.length == pytest.approx(4.0, abs=2e-3) and middle.path.length == pytest.approx(5.0, abs=1e-6)
    assert len(first.path.s) == 9 and len(last.path.s) == 41
    with pytest.raises(PathError, match=r"is not in the bag \(its topics: /odom_like, /plan\)"):
        read_bag_path(alone, "/nope")


def test_a_storage_file_alone_with_a_rosbags_that_reads_folders_only_says_so(tmp_path):
    """rosbags before 0.11 keyed its Reader's plugins by storage id (mcap, sqlite3) and read folders only."""
    from planner.io.bagio import _storage

    class FolderOnlyReader:  # the plugin table as rosbags 0.10 has it
        STORAGE_PLUGINS = {"mcap": object, "sqlite3": object}

    (tmp_path / "plan.mcap").write_bytes(b"")
    with pytest.raises(PathError, match=r"needs rosbags >= 0.11 .*give its rosbag2 folder instead"):
        _storage(tmp_path / "plan.mcap", FolderOnlyReader)
    assert _storage(tmp_path / "plan.mcap", Reader) == tmp_path / "plan.mcap"  # the installed one reads it


def test_bad_bags_and_arguments_are_typed_errors(checked, tmp_path):
    vehicle, _, report = checked
    with pytest.raises(PathError, match="no metadata.yaml"):
        read_bag_path(tmp_path, "/plan")
    (tmp_path / "plan.bag").write_text("ROS 1")
    with pytest.raises(PathError, match="not a rosbag2 folder, an .mcap or a .db3 file"):
        read_bag_path(tmp_path / "plan.bag", "/plan")
    with pytest.raises(PathError, match="does not exist"):
        read_bag_path(tmp_path / "gone.mcap", "/plan")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(PathError, match="cannot be read"):
        read_bag_path(tmp_path / "junk.mcap", "/plan")
    with pytest.raises(InputError, match="must be an integer"):
        read_bag_path(tmp_path, "/plan", index=1.0)  # type: ignore[arg-type]
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2\n")
    with pytest.raises(PathError, match="cannot be read"):
        read_bag_path(damaged, "/plan")
    (tmp_path / "a_file").write_text("keep me")
    with pytest.raises(InputError, match="not a rosbag2 folder; not replacing it"):
        write_bag(tmp_path / "a_file", vehicle, report.trajectory)
    assert (tmp_path / "a_file").read_text() == "keep me"
    for kwargs, field in (({"frame_id": ""}, "frame_id"), ({"prefix": "plan"}, "prefix"),
                          ({"footprint_spacing": 0.0}, "footprint_spacing"), ({"stamp_ns": -1}, "stamp_ns"),
                          ({"time": np.zeros(3)}, "time")):
        with pytest.raises(InputError) as info:
            write_bag(tmp_path / "x", vehicle, report.trajectory, **kwargs)
        assert info.value.field == field
    assert not (tmp_path / "x").exists()


def test_a_bag_is_replaced_whole_and_no_temporary_is_left(checked, tmp_path):
    vehicle, _, report = checked
    target = tmp_path / "bag"
    write_bag(target, vehicle, report.trajectory, frame_id="odom")
    write_bag(target, vehicle, report.trajectory, frame_id="map")
    _, msgs, _, _ = _messages(target)
    assert msgs["/trailer_planner/plan"].header.frame_id == "map"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


# ---------------------------------------------------------------- command line


def test_plan_verify_and_follow_write_bags_and_verify_reads_one(tmp_path, capsys):
    """plan --rosbag, then verify --bag of that bag's tractor topic, then follow --rosbag: one line of each."""
    from planner.cli.main import main

    repo = Path(__file__).resolve().parent.parent
    warehouse = str(repo / "maps" / "warehouse.yaml")
    bag = tmp_path / "plan_bag"
    code = main(["plan", "--map", warehouse, "--vehicle", "tugger-train", "--start", "18,5.3,0", "--goal", "52,5.3,0",
                 "--iterations", "300", "--time", "300", "--seed", "4", "--rosbag", str(bag)])
    assert code == 0, capsys.readouterr()
    types, msgs, meta, _ = _messages(bag)
    assert types["/trailer_planner/footprints"] == "visualization_msgs/msg/MarkerArray"
    assert len([t for t in types if t.startswith("/trailer_planner/units/")]) == 5  # tractor and 4 carts
    prov = json.loads(meta["custom_data"][PROVENANCE_KEY])
    assert prov["config"]["command"] == "plan"
    capsys.readouterr()
    code = main(["verify", "--map", warehouse, "--vehicle", "tugger-train", "--bag", str(bag),
                 "--topic", "/trailer_planner/plan", "--rosbag", str(tmp_path / "verify_bag")])
    out = capsys.readouterr().out
    assert code == 0 and "PASS" in out.upper(), out
    assert out.splitlines()[0] == f"bag: verifying message 1 of 1 on /trailer_planner/plan (0-based index 0) of {bag}"
    assert (tmp_path / "verify_bag" / "metadata.yaml").is_file()
    # the bag's .mcap file on its own (--bag FILE), its last message picked from the end, as JSON
    code = main(["verify", "--map", warehouse, "--vehicle", "tugger-train",
                 "--bag", str(bag / "trailer_planner_0.mcap"), "--topic", "/trailer_planner/plan",
                 "--bag-message", "-1", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["passed"] is True
    assert doc["bag_message"] == {"topic": "/trailer_planner/plan", "index": 0, "count": 1, "log_time_ns": 0}
    assert doc["provenance"]["config"]["bag_message"] == 0
    assert main(["verify", "--map", warehouse, "--vehicle", "tugger-train", "--bag", str(bag),
                 "--topic", "/trailer_planner/plan", "--bag-message", "1"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == (f"trailer-planner: {bag}: --bag-message = 1: the topic /trailer_planner/plan has 1 "
                           "message(s): give -1 to 0")
    assert len(err.strip().splitlines()) == 1
    assert main(["verify", "--map", warehouse, "--vehicle", "tugger-train", "plan.json", "--bag-message", "2"]) == 2
    assert "--bag-message = 2: picks a message of --bag; give --bag too" in capsys.readouterr().err
    assert main(["verify", "--map", warehouse, "--vehicle", "tugger-train", "--bag", str(bag)]) == 2
    assert "topic = '/plan': is not in the bag" in capsys.readouterr().err
    assert main(["verify", "--map", warehouse, "--vehicle", "tugger-train"]) == 2
    assert "give a path file or --bag" in capsys.readouterr().err
    (tmp_path / "plain").mkdir()
    assert main(["verify", "--map", warehouse, "--vehicle", "tugger-train", "--bag", str(bag),
                 "--topic", "/trailer_planner/plan", "--rosbag", str(tmp_path / "plain")]) == 2
    assert "not a rosbag2 folder" in capsys.readouterr().err
    line = tmp_path / "line.csv"
    line.write_text("x,y\n" + "\n".join(f"{x},20" for x in range(10, 60)))
    code = main(["follow", "--map", str(repo / "maps" / "open_field.yaml"), "--vehicle", "agv-cart", str(line),
                 "--rosbag", str(tmp_path / "follow_bag")])
    assert code == 0, capsys.readouterr()
    types, _, _, _ = _messages(tmp_path / "follow_bag")
    assert "/trailer_planner/units/trailer_1" in types
    assert sorted(p.name for p in tmp_path.iterdir()) == ["follow_bag", "line.csv", "plain", "plan_bag", "verify_bag"]


def test_geo_origin_on_the_command_line(tmp_path, capsys):
    from planner.cli.main import main

    out = tmp_path / "t.geojson"
    assert main(["turn-test", "semitrailer", "--geojson", str(out), "--geo-origin", "48.1,11.5,30"]) == 0
    doc = json.loads(out.read_text())
    assert doc["coordinate_frame"]["origin"] == {"lat_deg": 48.1, "lon_deg": 11.5, "heading_deg": 30.0}
    lon, lat = doc["features"][0]["geometry"]["coordinates"][0][0]
    assert abs(lon - 11.5) < 0.01 and abs(lat - 48.1) < 0.01
    capsys.readouterr()
    for bad, why in ((["--geo-origin", "48.1"], "must be LAT,LON"), (["--geo-origin", "95,11"], "lat_deg"),
                     (["--geo-origin", "48,11", "--no-geojson"], "give --geojson too")):
        argv = ["turn-test", "semitrailer"] + [a for a in bad if a != "--no-geojson"]
        if "--no-geojson" not in bad:
            argv += ["--geojson", str(tmp_path / "x.geojson")]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert why in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.geojson").exists()
