"""A transform buffer over a whole log: static and dynamic TF, interpolated in time, chained.

Sources: ``tf2_msgs/msg/TFMessage`` on ``/tf`` and ``/tf_static`` (ROS 2 and ROS 1 tf2) and ROS 1
``tf/tfMessage``. A message on a topic whose name ends in ``tf_static`` is static (valid at every
time); everything else is dynamic, indexed by the transform's header stamp.

Conventions: ``lookup(target, source, t)`` is the 4x4 homogeneous matrix ``T_target_source`` that
maps points expressed in ``source`` into ``target`` (tf2's ``lookupTransform(target, source)``).
Frame names are compared without a leading ``/`` (ROS 1 bags write ``/laser``).

The frames form a graph of (parent, child) edges; a lookup walks the shortest chain between the
two frames (edges can be traversed in either direction), so a tree whose parent assignment was
recorded by several publishers still resolves.

Time policy for dynamic edges: between two samples, translation is interpolated linearly and
rotation by slerp. Before the first or after the last sample the nearest sample is used if it is
within ``tolerance_ns`` (default 0.2 s, about two periods of a 10 Hz odometry publisher), else
TransformNotFound says how far outside the buffered range the request is. tf2 itself refuses any
extrapolation; the tolerance exists because a scan's stamp often precedes the first odometry
message of a log by a few milliseconds.

Memory: each dynamic sample is 7 float64 + a stamp; a 10 Hz TF edge for an hour is ~2 MB.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import TransformNotFound
from .messages import quaternion_matrix, stamp_ns
from .sources import LogReader

DEFAULT_TOLERANCE_NS = 200_000_000


def _frame(name: str) -> str:
    return str(name).lstrip("/")


def _slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions (x, y, z, w), shortest arc."""
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    # atan2 of the perpendicular part stays accurate for tiny angles, where acos(d) does not
    perp = q1 - d * q0
    theta = math.atan2(float(np.linalg.norm(perp)), d)
    if theta < 1e-12:
        return q0
    s = math.sin(theta)
    return (math.sin((1 - u) * theta) / s) * q0 + (math.sin(u * theta) / s) * q1


def _normalised(q: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(q)
    return q / n if n > 0 else np.array([0.0, 0.0, 0.0, 1.0])


def matrix_from(translation: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """4x4 homogeneous matrix from a translation (3,) and a quaternion (x, y, z, w)."""
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(quaternion)
    m[:3, 3] = translation
    return m


@dataclass
class _Edge:
    """Samples of T_parent_child; static edges hold a single sample."""

    static: bool
    stamps: list[int] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)  # (7,) tx ty tz qx qy qz qw
    _sorted: tuple[np.ndarray, np.ndarray] | None = None

    def add(self, t_ns: int, pose: np.ndarray) -> None:
        if self.static:
            self.stamps, self.poses = [t_ns], [pose]
        else:
            self.stamps.append(t_ns)
            self.poses.append(pose)
        self._sorted = None

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if self._sorted is None:
            t = np.asarray(self.stamps, dtype=np.int64)
            p = np.asarray(self.poses, dtype=np.float64).reshape(-1, 7)
            order = np.argsort(t, kind="stable")
            self._sorted = (t[order], p[order])
        return self._sorted


class TransformBuffer:
    """All transforms of a log; see the module doc for conventions and the time policy."""

    def __init__(self, tolerance_ns: int = DEFAULT_TOLERANCE_NS) -> None:
        self.tolerance_ns = int(tolerance_ns)
        self._edges: dict[tuple[str, str], _Edge] = {}
        self._adjacent: dict[str, set[str]] = {}

    # ------------------------------------------------------------------ filling

    def set_transform(
        self, parent: str, child: str, stamp_ns_: int, translation: Iterable[float], rotation: Iterable[float],
        *, static: bool = False,
    ) -> None:
        """Record T_parent_child at ``stamp_ns_``; ``rotation`` is a quaternion (x, y, z, w)."""
        parent, child = _frame(parent), _frame(child)
        pose = np.concatenate([np.asarray(list(translation), float), _normalised(np.asarray(list(rotation), float))])
        edge = self._edges.get((parent, child))
        if edge is None or edge.static != static:
            edge = self._edges[(parent, child)] = _Edge(static)
        edge.add(int(stamp_ns_), pose)
        self._adjacent.setdefault(parent, set()).add(child)
        self._adjacent.setdefault(child, set()).add(parent)

    def add_message(self, msg: Any, *, static: bool) -> None:
        """Add every transform of a TFMessage / tfMessage."""
        for tr in msg.transforms:
            t, r = tr.transform.translation, tr.transform.rotation
            self.set_transform(
                tr.header.frame_id, tr.child_frame_id, stamp_ns(tr.header),
                (t.x, t.y, t.z), (r.x, r.y, r.z, r.w), static=static,
            )

    # ------------------------------------------------------------------ queries

    def frames(self) -> list[str]:
        return sorted(self._adjacent)

    def has_frame(self, frame: str) -> bool:
        return _frame(frame) in self._adjacent

    def root(self, frame: str) -> str:
        """The root of ``frame``'s tree: follow child -> parent edges until a frame has no parent."""
        parents = {c: p for (p, c) in self._edges}
        f, seen = _frame(frame), set()
        while f in parents and f not in seen:
            seen.add(f)
            f = parents[f]
        return f

    def time_range_ns(self, parent: str, child: str) -> tuple[int, int] | None:
        """First and last stamp of a dynamic edge, None for a static or unknown one."""
        edge = self._edges.get((_frame(parent), _frame(child)))
        if edge is None or edge.static:
            return None
        t, _ = edge.arrays()
        return int(t[0]), int(t[-1])

    def _check_tree(self, target: str, source: str, frames: list[str]) -> None:
        """TransformNotFound when a frame on the way has several parents or its ancestors form a
        cycle: TF is a tree, and with either fault the transform depends on which edge is taken."""
        parents: dict[str, list[str]] = {}
        for p, c in self._edges:
            parents.setdefault(c, []).append(p)
        for f in frames:
            seen = [f]
            while f in parents:
                if len(parents[f]) > 1:
                    names = ", ".join(sorted(parents[f]))
                    raise TransformNotFound(target, source, None, f"frame {f!r} has several parents ({names}); TF must be a tree")
                f = parents[f][0]
                if f in seen:
                    cycle = " -> ".join(seen[seen.index(f):] + [f])
                    raise TransformNotFound(target, source, None, f"the TF frames form a cycle ({cycle})")
                seen.append(f)

    def _chain(self, target: str, source: str) -> list[str]:
        """Frames from source to target (BFS, shortest chain); raises TransformNotFound for an
        unknown frame, disconnected frames, or a chain through a frame with several parents or a cycle."""
        if source == target:
            return [source]
        for f in (target, source):
            if f not in self._adjacent:
                known = ", ".join(self.frames()) or "none"
                raise TransformNotFound(target, source, None, f"unknown frame {f!r} (known frames: {known})")
        self._check_tree(target, source, [target, source])
        previous = {source: ""}
        queue = deque([source])
        while queue:
            f = queue.popleft()
            for g in sorted(self._adjacent[f]):
                if g not in previous:
                    previous[g] = f
                    if g == target:
                        chain = [g]
                        while chain[-1] != source:
                            chain.append(previous[chain[-1]])
                        return chain[::-1]
                    queue.append(g)
        raise TransformNotFound(target, source, None, "the frames are not connected (no chain of transforms)")

    def _edge_matrix(self, parent: str, child: str, t_ns: int, target: str, source: str) -> np.ndarray:
        edge = self._edges[(parent, child)]
        stamps, poses = edge.arrays()
        if edge.static or len(stamps) == 1 and abs(t_ns - stamps[0]) <= self.tolerance_ns:
            return matrix_from(poses[0, :3], poses[0, 3:])
        i = int(np.searchsorted(stamps, t_ns, side="right"))
        if i == 0 or i == len(stamps):
            j = 0 if i == 0 else len(stamps) - 1
            gap = abs(int(stamps[j]) - t_ns)
            if gap > self.tolerance_ns:
                side = "before the first" if i == 0 else "after the last"
                raise TransformNotFound(
                    target, source, t_ns,
                    f"{gap / 1e9:.3f} s {side} {parent}->{child} transform "
                    f"(buffered {stamps[0] / 1e9:.3f}..{stamps[-1] / 1e9:.3f} s, tolerance {self.tolerance_ns / 1e9:.3f} s)",
                )
            return matrix_from(poses[j, :3], poses[j, 3:])
        t0, t1 = int(stamps[i - 1]), int(stamps[i])
        u = 0.0 if t1 == t0 else (t_ns - t0) / (t1 - t0)
        p0, p1 = poses[i - 1], poses[i]
        return matrix_from(p0[:3] + u * (p1[:3] - p0[:3]), _slerp(p0[3:], p1[3:], u))

    def lookup(self, target: str, source: str, time_ns: int) -> np.ndarray:
        """T_target_source (4, 4) at ``time_ns``; raises TransformNotFound."""
        target, source = _frame(target), _frame(source)
        chain = self._chain(target, source)
        m = np.eye(4)
        # Walk source -> target: each step a -> b multiplies by T_b_a on the left.
        for a, b in zip(chain[:-1], chain[1:]):
            if (b, a) in self._edges:  # b is a's parent
                step = self._edge_matrix(b, a, time_ns, target, source)
            else:
                step = np.linalg.inv(self._edge_matrix(a, b, time_ns, target, source))
            m = step @ m
        return m

    def latest_time_ns(self, target: str, source: str) -> int:
        """The latest time at which every dynamic edge of the target-source chain has data
        (the minimum of their last stamps); 0 when the chain is all static."""
        chain = self._chain(_frame(target), _frame(source))
        last = []
        for a, b in zip(chain[:-1], chain[1:]):
            edge = self._edges.get((b, a)) or self._edges[(a, b)]
            if not edge.static:
                last.append(int(edge.arrays()[0][-1]))
        return min(last) if last else 0

    def pose_2d(self, target: str, source: str, time_ns: int) -> tuple[float, float, float]:
        """(x, y, yaw) of frame ``source`` in ``target`` at ``time_ns`` (yaw from the rotated x axis)."""
        m = self.lookup(target, source, time_ns)
        return float(m[0, 3]), float(m[1, 3]), math.atan2(m[1, 0], m[0, 0])


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (N, 3) points -> (N, 3) float64."""
    p = np.asarray(points, dtype=np.float64)
    return p @ matrix[:3, :3].T + matrix[:3, 3]


def read_transforms(log: LogReader, tolerance_ns: int = DEFAULT_TOLERANCE_NS) -> TransformBuffer:
    """One pass over every TF topic of an open log into a buffer (static: topics ending in
    ``tf_static``). The buffer is small next to the log (see the module doc)."""
    buf = TransformBuffer(tolerance_ns)
    topics = [t.topic for t in log.find_topics("tf")]
    for m in log.messages(topics):
        buf.add_message(m.msg, static=m.topic.rstrip("/").endswith("tf_static"))
    return buf
