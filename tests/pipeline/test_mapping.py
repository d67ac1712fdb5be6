"""Logs / clouds -> obstacle points or rasters: synthetic scenes with known answers, real data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from hexgrid import CellState
from pipeline.errors import EmptyCloud, NoFreeCell, NoMapData, TopicNotFound, TransformNotFound
from pipeline.mapping import (
    CloudConfig,
    build_map_from_log,
    last_goal,
    load_map,
    map_snapshots,
    obstacles_from_cloud,
    vehicle_pose,
)
from pipeline.maps import read_cloud, read_map_yaml
from pipeline.messages import decode_laserscan, stamp_ns
from pipeline.sources import LogReader
from pipeline.tf import read_transforms, transform_points
from pipeline.voxels import VoxelAccumulator

S = 1_000_000_000
LAYOUTS = [
    dict(layout=(("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4"))),
    dict(layout=(("x", "f8"), ("y", "f8"), ("z", "f8")), bigendian=True),
    dict(layout=(("ring", "u2"), ("z", "f4"), ("y", "f4"), ("x", "f4")), pad=6),
    dict(layout=(("x", "f4"), ("y", "f4"), ("z", "f4")), height=2, row_pad=3),
]


def scene(rng) -> np.ndarray:
    """World points: ground z=0 over [-6, 6]^2, a wall x=5 (0..3 m high), a 0.4 m box at (2, 2)
    1 m high, and a 0.6 m sign 2.5..2.8 m above the ground at (-3, -3) (above the 2 m band)."""
    g = rng.uniform(-6, 6, (6000, 2))
    ground = np.c_[g, rng.normal(0, 0.01, len(g))]
    wall = np.c_[np.full(1500, 5.0), rng.uniform(-5, 5, 1500), rng.uniform(0, 3, 1500)]
    box = np.c_[rng.uniform(1.8, 2.2, (600, 2)), rng.uniform(0, 1, 600)]
    sign = np.c_[rng.uniform(-3.3, -2.7, (300, 2)), rng.uniform(2.5, 2.8, 300)]
    return np.concatenate([ground, wall, box, sign])


def se3(x, y, z, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1.0]])


def cloud_log(ros, tmp_path, *, map_frame=True, nan_only=False, n_clouds=8):
    """map -> odom (static), odom -> base_link (10 Hz), base_link -> lidar (static, 1.5 m up, yaw 90)."""
    rng = np.random.default_rng(1)
    world = scene(rng)
    m_o = se3(1.0, -0.5, 0.0, 0.3)
    b_l = se3(0.2, 0.0, 1.5, math.pi / 2)
    msgs = []
    if map_frame:
        msgs.append(("/tf_static", "tf2_msgs/msg/TFMessage", 0, ros.tf_message(ros.transform("map", "odom", 0, 1.0, -0.5, 0.3))))
    msgs.append(("/tf_static", "tf2_msgs/msg/TFMessage", 0,
                 ros.tf_message(ros.transform("base_link", "lidar", 0, 0.2, 0.0, math.pi / 2, z=1.5))))

    def odom_pose(t):  # a curved drive, in odom
        u = t / S
        return (0.5 * u - 1.0, 0.2 * u * u, 0.1 * u)

    for k in range(0, 11):
        t = k * S // 10 * 4  # 0 .. 4 s, every 0.4 s
        x, y, yaw = odom_pose(t)
        msgs.append(("/tf", "tf2_msgs/msg/TFMessage", t, ros.tf_message(ros.transform("odom", "base_link", t, x, y, yaw))))
    for i in range(n_clouds):
        t = int((0.3 + 0.45 * i) * S)  # between TF samples: exercises interpolation
        # the buffer interpolates linearly between TF samples, so the truth is the lerp, not the curve
        k = t // (4 * S // 10)
        t0, t1 = k * 4 * S // 10, (k + 1) * 4 * S // 10
        p0, p1 = np.array(odom_pose(t0)), np.array(odom_pose(t1))
        x, y, yaw = p0 + (t - t0) / (t1 - t0) * (p1 - p0)
        w_l = (m_o if map_frame else np.eye(4)) @ se3(x, y, 0, yaw) @ b_l
        local = transform_points(np.linalg.inv(w_l), world if map_frame else transform_points(np.linalg.inv(m_o), world))
        if nan_only:
            local = np.full_like(local[:10], np.nan)
        msgs.append(("/points", "sensor_msgs/msg/PointCloud2", t, ros.pointcloud2(local, t, "lidar", **LAYOUTS[i % 4])))
    return ros.write_mcap(tmp_path / "clouds.mcap", msgs), world, m_o


def test_clouds_with_tf_give_the_obstacles(ros, tmp_path):
    path, world, _ = cloud_log(ros, tmp_path)
    md = build_map_from_log(path, config=CloudConfig(voxel_m=0.05))
    assert md.frame_id == "map" and md.raster is None and md.stats["ground_ransac"] == 1.0
    p = md.points
    near_wall = np.abs(p[:, 0] - 5.0) < 0.06
    near_box = (np.abs(p[:, 0] - 2.0) < 0.26) & (np.abs(p[:, 1] - 2.0) < 0.26)
    assert np.all(near_wall | near_box), p[~(near_wall | near_box)][:5]  # no ground, no sign
    assert near_box.sum() >= 40 and near_wall.sum() >= 150  # 0.05 m columns: box 8x8, wall 200 long
    assert md.bounds == pytest.approx((-6, -6, 6, 6), abs=0.1)


def test_clouds_accumulate_only_up_to_the_requested_time(ros, tmp_path):
    """Replay builds the map as it stood at each update: clouds logged later must not leak in."""
    path, _, _ = cloud_log(ros, tmp_path)
    cfg = CloudConfig(voxel_m=0.05)
    first = build_map_from_log(path, config=cfg, at_time_ns=int(0.3 * S))  # the first cloud only
    three = build_map_from_log(path, config=cfg, at_time_ns=int(1.2 * S))  # clouds at 0.3, 0.75, 1.2 s
    every = build_map_from_log(path, config=cfg)
    assert first.stats["points_in"] < three.stats["points_in"] < every.stats["points_in"]
    assert first.stamp_ns == int(0.3 * S) and three.stamp_ns == int(1.2 * S)
    with pytest.raises(EmptyCloud):
        build_map_from_log(path, config=cfg, at_time_ns=int(0.1 * S))  # before the first cloud


def test_map_snapshots_equal_separate_builds_from_one_pass(ros, tmp_path):
    path, _, _ = cloud_log(ros, tmp_path)
    cfg = CloudConfig(voxel_m=0.05)
    times = [int(0.3 * S), int(0.75 * S), int(1.2 * S), None]
    snaps = list(map_snapshots(path, times, config=cfg))
    assert len(snaps) == len(times)
    for t, snap in zip(times, snaps):
        alone = build_map_from_log(path, config=cfg, at_time_ns=t)
        np.testing.assert_array_equal(snap.points, alone.points)
        assert (snap.stamp_ns, snap.frame_id, snap.bounds, snap.stats) == (alone.stamp_ns, alone.frame_id, alone.bounds, alone.stats)
    # an early time comes first and fails alone; times must ascend
    with pytest.raises(EmptyCloud):
        next(map_snapshots(path, [int(0.1 * S), int(1.2 * S)], config=cfg))
    with pytest.raises(ValueError, match="ascending"):
        next(map_snapshots(path, [int(1.2 * S), int(0.3 * S)], config=cfg))


def test_odom_fallback_without_map_frame(ros, tmp_path):
    path, world, m_o = cloud_log(ros, tmp_path, map_frame=False)
    md = build_map_from_log(path)
    assert md.frame_id == "odom"
    # the wall x=5 in map is the line through m_o^-1 in odom
    inv = np.linalg.inv(m_o)
    wall_odom = transform_points(inv, np.c_[np.full(5, 5.0), np.linspace(-5, 5, 5), np.zeros(5)])[:, :2]
    u = (wall_odom[-1] - wall_odom[0]) / np.linalg.norm(wall_odom[-1] - wall_odom[0])
    v = md.points - wall_odom[0]
    d = np.abs(u[0] * v[:, 1] - u[1] * v[:, 0])  # distance to the wall line
    assert np.mean(d < 0.06) > 0.5


def test_height_band_is_configurable(ros, tmp_path):
    path, *_ = cloud_log(ros, tmp_path)
    md = build_map_from_log(path, config=CloudConfig(height_band_m=(2.4, 2.9)))
    near_sign = (np.abs(md.points[:, 0] + 3) < 0.35) & (np.abs(md.points[:, 1] + 3) < 0.35)
    near_wall = np.abs(md.points[:, 0] - 5.0) < 0.06
    assert np.all(near_sign | near_wall) and near_sign.sum() > 20


def test_nan_only_clouds(ros, tmp_path):
    path, *_ = cloud_log(ros, tmp_path, nan_only=True)
    with pytest.raises(EmptyCloud, match="no finite points"):
        build_map_from_log(path)


def test_missing_transform(ros, tmp_path):
    t = S
    msgs = [("/tf", "tf2_msgs/msg/TFMessage", t, ros.tf_message(ros.transform("odom", "base_link", t, 0, 0, 0))),
            ("/points", "sensor_msgs/msg/PointCloud2", t, ros.pointcloud2(np.ones((3, 3)), t, "velodyne"))]
    with pytest.raises(TransformNotFound, match="unknown frame 'velodyne'"):
        build_map_from_log(ros.write_mcap(tmp_path / "x.mcap", msgs))


def test_no_map_source(ros, tmp_path):
    p = ros.write_mcap(tmp_path / "g.mcap", [("/goal_pose", "geometry_msgs/msg/PoseStamped", 1, ros.pose_stamped(1, 2, 0.5, 1))])
    with pytest.raises(NoMapData, match=r"available topics: /goal_pose \(geometry_msgs/msg/PoseStamped\)"):
        build_map_from_log(p)
    with pytest.raises(TopicNotFound):
        build_map_from_log(p, cloud_topic="/points")


def test_occupancy_grid_latest_and_at_time(ros, tmp_path):
    a = np.zeros((4, 6), np.int8)
    b = np.full((4, 6), 100, np.int8)
    b[1, 2] = 0
    msgs = [("/map", "nav_msgs/msg/OccupancyGrid", 1 * S, ros.occupancy_grid(a, 1 * S, 0.25, origin=(2.0, 1.0, math.pi / 2))),
            ("/map", "nav_msgs/msg/OccupancyGrid", 5 * S, ros.occupancy_grid(b, 5 * S, 0.25, origin=(2.0, 1.0, math.pi / 2)))]
    p = ros.write_mcap(tmp_path / "m.mcap", msgs)
    latest = build_map_from_log(p)
    assert latest.stamp_ns == 5 * S and latest.frame_id == "map"
    assert np.sum(latest.raster.states == CellState.FREE) == 1
    early = build_map_from_log(p, at_time_ns=3 * S)
    assert early.stamp_ns == 1 * S and np.all(early.raster.states == CellState.FREE)
    # rotated 90 deg: the 6 columns run along +y, the 4 rows along -x
    assert early.bounds == pytest.approx((2.0 - 1.0, 1.0, 2.0, 1.0 + 1.5))
    with pytest.raises(TopicNotFound):
        build_map_from_log(p, at_time_ns=0)
    # one pass for several times: the grid valid at each
    assert [m.stamp_ns for m in map_snapshots(p, [1 * S, 3 * S, 5 * S, 9 * S, None])] == [1 * S, 1 * S, 5 * S, 5 * S, 5 * S]
    q = ros.write_mcap(tmp_path / "full.mcap", [("/map", "nav_msgs/msg/OccupancyGrid", 1, ros.occupancy_grid(np.full((2, 2), 100), 1, 1.0))])
    with pytest.raises(NoFreeCell):
        build_map_from_log(q)


def test_scans_skip_ground_removal(ros, tmp_path):
    """A scan of a circle of radius 3 around base_link: all points kept, at radius 3 in odom."""
    t = 2 * S
    msgs = [("/tf", "tf2_msgs/msg/TFMessage", t, ros.tf_message(ros.transform("odom", "base_link", t, 1.0, 2.0, 0.5))),
            ("/tf_static", "tf2_msgs/msg/TFMessage", 0, ros.tf_message(ros.transform("base_link", "laser", 0, 0, 0, 0, z=0.3))),
            ("/scan", "sensor_msgs/msg/LaserScan", t, ros.laserscan(np.full(180, 3.0), t, "laser", range_max=5.0))]
    md = build_map_from_log(ros.write_mcap(tmp_path / "s.mcap", msgs))
    r = np.hypot(md.points[:, 0] - 1.0, md.points[:, 1] - 2.0)
    assert md.frame_id == "odom" and len(md.points) > 100
    np.testing.assert_allclose(r, 3.0, atol=0.05)


def test_last_goal(ros, tmp_path):
    msgs = [("/goal_pose", "geometry_msgs/msg/PoseStamped", t, ros.pose_stamped(t / S, 0, 0.1 * t / S, t)) for t in (S, 2 * S)]
    p = ros.write_mcap(tmp_path / "g.mcap", msgs)
    g = last_goal(p)
    assert (g.x, g.yaw, g.frame_id, g.stamp_ns) == pytest.approx((2.0, 0.2, "map", 2 * S))
    with pytest.raises(TopicNotFound):
        last_goal(p, "/other_goal")
    assert last_goal(ros.write_mcap(tmp_path / "n.mcap", [])) is None


def test_voxel_memory_bounded_by_the_map():
    """50 fresh samplings of the same scene (like 50 lidar sweeps): the voxel count stays under
    the number of voxels the scene's surfaces can touch, so memory is set by the map."""
    rng = np.random.default_rng(0)
    acc = VoxelAccumulator(0.1)
    for _ in range(50):
        acc.add_points(scene(rng))
    # voxels the surfaces can touch at 0.1 m (ground noise straddles z = 0):
    # ground 2 layers x 121^2, wall 2 x 101 x 31, box 5 x 5 x 11, sign 7 x 7 x 4
    bound = 2 * 121**2 + 2 * 101 * 31 + 5 * 5 * 11 + 7 * 7 * 4
    assert acc.points_in == 50 * 8400 and len(acc) <= bound
    assert acc.nbytes <= 40 * 2 * (1 << int(bound - 1).bit_length())  # load factor <= 0.5, 40 B per slot


def test_voxel_centroids_match_numpy_oracle():
    rng = np.random.default_rng(3)
    p = rng.uniform(-3, 3, (5000, 3))
    m = np.array([[0, -1, 0, 1.0], [1, 0, 0, -2.0], [0, 0, 1, 0.5], [0, 0, 0, 1]])
    acc = VoxelAccumulator(0.5, initial_capacity=16)  # forces several rehashes
    acc.add_points(p, m)
    w = transform_points(m, p)
    keys, inv = np.unique(np.floor(w / 0.5).astype(int), axis=0, return_inverse=True)
    sums = np.zeros((len(keys), 3))
    np.add.at(sums, inv.reshape(-1), w)
    expected = sums / np.bincount(inv.reshape(-1))[:, None]
    got = acc.points()
    got = got[np.lexsort(np.floor(got / 0.5).astype(int).T[::-1])]
    np.testing.assert_allclose(got, expected, atol=1e-6)  # sums kept in integer micrometres


# ------------------------------------------------------------------ real data


def test_real_clouds_give_plausible_obstacle_maps(shared_data):
    for name, lo in (("cloudini_lidar.pcd", 5000), ("ndt_omp_251370668.pcd", 1000), ("small_gicp_source.ply", 1000),
                     ("pcl_room_scan1.pcd", 1000)):
        pts_in = len(read_cloud(shared_data / "clouds" / name))
        md = load_map(shared_data / "clouds" / name)
        n = len(md.points)
        # obstacles: a fraction of the input (the ground and the overhead parts are gone), inside the bounds
        assert lo <= n < 0.6 * pts_in, (name, n, pts_in)
        xmin, ymin, xmax, ymax = md.bounds
        assert np.all((md.points >= (xmin, ymin)) & (md.points <= (xmax, ymax)))


def test_ply_and_pcd_copy_give_the_same_obstacles(shared_data):
    a = load_map(shared_data / "clouds" / "ndt_omp_251371071.pcd").points
    b = load_map(shared_data / "clouds" / "small_gicp_source.ply").points
    assert abs(len(a) - len(b)) <= 0.02 * len(a)


def test_tilt_laser_bag_scans(shared_data):
    md = build_map_from_log(shared_data / "logs" / "plotjuggler_tilt_laser.bag")
    # the bag's TF tree has no map or odom frame: its root is /tilt_base (the scans' root frame)
    assert md.frame_id == "tilt_base"
    assert len(md.points) > 1000 and np.isfinite(md.points).all()


MAC = "macfirst_floor_take_2_0"
#: odom -> map alignment (x, y, yaw) of the Olin log: found offline by an exhaustive search over
#: yaw (2 deg steps, 0..360) x translation (FFT cross-correlation on a 6 cm grid) of the first 10
#: scans against the map's "within 0.2 m of an occupied pixel" mask, then a local hill climb.
#: The log has odom -> base_link but no map -> odom, so one rigid SE(2) alignment is all there is.
ODOM_IN_MAP = (0.565, 0.911, 6.2603)


def _olin_distance(shared_data):
    r = read_map_yaml(shared_data / "maps" / "olin_mac_1st_floor_final.yaml")
    occ = r.states == CellState.OCCUPIED
    dist = ndimage.distance_transform_edt(~occ) * r.resolution_m

    def frac(points_odom, T, tol=0.2):
        x, y, yaw = T
        c, s = math.cos(yaw), math.sin(yaw)
        w = points_odom @ np.array([[c, s], [-s, c]]) + (x, y)
        f = np.floor(r.world_to_frame(w) / r.resolution_m).astype(int)
        ok = (f[:, 1] >= 0) & (f[:, 1] < occ.shape[0]) & (f[:, 0] >= 0) & (f[:, 0] < occ.shape[1])
        d = np.full(len(w), np.inf)
        d[ok] = dist[f[ok, 1], f[ok, 0]]
        return float(np.mean(d <= tol))

    return frac


def _climb(frac, pts, T):
    best = frac(pts, T)
    for step in (0.06, 0.02):
        improved = True
        while improved:
            improved = False
            for d in ((step, 0, 0), (-step, 0, 0), (0, step, 0), (0, -step, 0), (0, 0, step / 5), (0, 0, -step / 5)):
                c = (T[0] + d[0], T[1] + d[1], T[2] + d[2])
                if (s := frac(pts, c)) > best:
                    best, T, improved = s, c, True
    return T, best


def test_olin_scans_line_up_with_the_map(shared_data):
    """LaserScans + TF (odom frame) of the real log against the matching Olin map.

    Measured: the first 10 scans (1.5 s, before odometry drifts) put ~84 % of their points within
    0.2 m of an occupied map pixel; the whole drive (46 s, 357 scans, one rigid alignment) ~59 %,
    the loss being wheel-odometry drift (per-scan agreement falls from 0.84 to ~0.25 by the end).
    The metric is sharp: shifting the alignment 0.5 m across the corridor (x) or turning it 5 deg
    drops the early agreement to ~24 % / ~17 %; 0.5 m along the corridor (y) only to ~76 %.
    """
    frac = _olin_distance(shared_data)
    with LogReader(shared_data / "logs" / f"{MAC}.db3") as log:
        tf = read_transforms(log)
        first = []
        for i, m in enumerate(log.messages(["/scan"])):
            if i == 10:
                break
            first.append(transform_points(tf.lookup("odom", m.msg.header.frame_id, stamp_ns(m.msg.header)),
                                          decode_laserscan(m.msg))[:, :2])
    first = np.concatenate(first)
    T, early = _climb(frac, first, ODOM_IN_MAP)
    assert early >= 0.80
    assert np.hypot(T[0] - ODOM_IN_MAP[0], T[1] - ODOM_IN_MAP[1]) < 0.1  # the pinned alignment is the optimum
    off = {k: frac(first, tuple(a + b for a, b in zip(T, d)))
           for k, d in (("x", (0.5, 0, 0)), ("y", (0, 0.5, 0)), ("yaw", (0, 0, math.radians(5))))}
    assert off["x"] < 0.4 and off["yaw"] < 0.4 and off["y"] < early - 0.05
    md = build_map_from_log(shared_data / "logs" / f"{MAC}.db3")
    assert md.frame_id == "odom"  # no map frame in this log
    _, whole = _climb(frac, md.points, T)
    assert whole >= 0.5
    p = vehicle_pose(shared_data / "logs" / f"{MAC}.db3")
    assert p.frame_id == "odom" and p.stamp_ns == pytest.approx(1663967421.7 * S, abs=0.1 * S)


def test_statistical_outlier_removal():
    rng = np.random.default_rng(5)
    wall = np.c_[rng.uniform(0, 4, 2000), np.full(2000, 1.0), rng.uniform(0.3, 1.5, 2000)]
    stray = np.array([[2.0, -3.0, 1.0], [-2.0, 4.0, 0.8], [3.0, 3.0, 1.2]])  # isolated returns
    pts = np.concatenate([wall, stray])
    cfg = CloudConfig(remove_ground=False)
    kept, _ = obstacles_from_cloud(pts, cfg)
    assert np.sum(np.abs(kept[:, 1] - 1.0) > 0.5) == 3
    cleaned, _ = obstacles_from_cloud(pts, CloudConfig(remove_ground=False, outlier_neighbours=10))
    assert np.all(np.abs(cleaned[:, 1] - 1.0) < 0.1) and len(cleaned) > 0.9 * (len(kept) - 3)


def test_empty_log_has_no_map(ros, tmp_path):
    with pytest.raises(NoMapData, match="the log has no topics"):
        build_map_from_log(ros.write_mcap(tmp_path / "e.mcap", []))


def test_vehicle_pose_from_odometry_only_log(shared_data):
    """robot_localization_test1.bag has no TF: the last Odometry message is the pose."""
    path = shared_data / "logs" / "robot_localization_test1.bag"
    p = vehicle_pose(path)
    with LogReader(path) as log:
        *_, last = log.messages(["/husky_velocity_controller/odom"])
    assert (p.x, p.y, p.frame_id) == (last.msg.pose.pose.position.x, last.msg.pose.pose.position.y, "odom")
    assert last_goal(shared_data / "logs" / "reductstore_nissan_demo.mcap") is None
