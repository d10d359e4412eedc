"""A detector in Python: objects from the depth frame's instance ids, with its own confidence model.

Swap it in for the built-in detector of the semantic (or mission) pipeline:

    vantage run --env A --pipeline semantic --swap detector="python3 python/examples/instance_detector.py"

Each depth frame carries, per pixel, the z-depth and an instance id, and per instance id its COCO
class. For every instance with at least MIN_PIXELS pixels in range, this detector back-projects
the pixels at the robot's estimated pose at the frame's stamp (the SLAM estimate moved by the
odometry since its stamp), takes their centroid, and moves it away from the camera by half the
class's typical depth (the visible surface is the object's front). Its confidence is

    c = PEAK * sqrt(visible) * falloff,  visible = min(1, pixels / expected pixels at that depth),
    falloff = 1 within the class's verification distance d_v, exp(-(d - d_v) / d_v) beyond,

so that an object is verified (c >= th_o) from close enough and a far glimpse stays low. Objects
are keyed by instance id; one enters the map after MIN_OBSERVATIONS frames; its position is the
pixel-weighted mean of its frames' estimates. The map goes out whenever it changed.
"""

import math
import sys
import tomllib
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))

from vantage_stage import Stage  # noqa: E402
from vantage_stage import messages as m  # noqa: E402

MIN_PIXELS = 20
MIN_OBSERVATIONS = 2
PEAK = 0.95
ODOMETRY_KEPT = 200


def class_table():
    """Per COCO class id: (typical depth in metres, verification distance in metres)."""
    names = (REPO / "shared/world/data/coco.names").read_text().split("\n")
    with open(REPO / "processes/detector/data/verification_distances.toml", "rb") as f:
        classes = tomllib.load(f)["classes"]
    return [(classes[n]["size_m"][1], classes[n]["size_m"][2], classes[n]["d_verify_m"]) for n in names if n]


def compose(a, b):
    """Pose a followed by the relative pose b (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def between(a, b):
    """The pose of b relative to a."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return (c * dx + s * dy, -s * dx + c * dy, b[2] - a[2])


class InstanceDetector:
    def __init__(self, config):
        self.th_o = config.get("th_o", 0.5)
        self.classes = class_table()
        self.odometry = {}  # stamp -> pose
        self.estimate = None  # (stamp, pose)
        self.objects = {}  # instance id -> dict
        self.version = 0

    def pose_at(self, stamp_ns):
        if self.estimate is None:
            return None
        est_stamp, est = self.estimate
        then, now = self.odometry.get(est_stamp), self.odometry.get(stamp_ns)
        return compose(est, between(then, now)) if then and now else est

    def detect(self, frame, robot):
        """Per visible instance: (id, class, pixel count, centroid in the map, camera position)."""
        w, h = frame.width, frame.height
        depth = np.ctypeslib.as_array(frame.depth_m)[: w * h].astype(np.float64)
        inst = np.ctypeslib.as_array(frame.instance)[: w * h]
        ok = (inst > 0) & np.isfinite(depth) & (depth >= frame.range_min_m) & (depth <= frame.range_max_m)
        ids, counts = np.unique(inst[ok], return_counts=True)
        if len(ids) == 0:
            return []
        pix = np.flatnonzero(ok)
        z, u, v = depth[pix], (pix % w).astype(np.float64), (pix // w).astype(np.float64)
        # Optical frame (x right, y down, z forward) to the mount (x forward, y left, z up), then
        # tilted down, then to the map at the robot's pose.
        fwd, left, up = z, -(u - frame.cx) / frame.fx * z, -(v - frame.cy) / frame.fy * z
        t = frame.tilt_down_rad
        fwd, up = fwd * math.cos(t) + up * math.sin(t), -fwd * math.sin(t) + up * math.cos(t)
        fwd = fwd + frame.mount_x_m
        c, s = math.cos(robot[2]), math.sin(robot[2])
        points = np.stack([robot[0] + c * fwd - s * left, robot[1] + s * fwd + c * left, frame.mount_z_m + up])
        order = np.searchsorted(ids, inst[pix])
        sums = np.stack([np.bincount(order, weights=p, minlength=len(ids)) for p in points])
        camera = (robot[0] + c * frame.mount_x_m, robot[1] + s * frame.mount_x_m)
        found = []
        for k, (i, n) in enumerate(zip(ids.tolist(), counts.tolist())):
            cls = int(frame.instance_class[i]) if i < m.MAX_INSTANCES else m.NO_CLASS
            if n >= MIN_PIXELS and cls < len(self.classes):
                found.append((i, cls, n, sums[:, k] / n, camera))
        return found

    def observe(self, detection, frame, stamp_ns):
        i, cls, n, centre, camera = detection
        depth_m, height_m, d_verify = self.classes[cls]
        away = centre[:2] - camera
        d = float(np.hypot(*away))
        centre = centre.copy()
        centre[:2] += away / max(d, 1e-6) * depth_m / 2
        expected = frame.fx * frame.fy * depth_m * height_m / max(d, 0.3) ** 2
        falloff = 1.0 if d <= d_verify else math.exp(-(d - d_verify) / d_verify)
        conf = PEAK * math.sqrt(min(1.0, n / max(expected, 1.0))) * falloff
        o = self.objects.setdefault(i, {"class": cls, "sum": np.zeros(3), "weight": 0.0, "n": 0, "first": conf})
        o["sum"] += centre * n
        o["weight"] += n
        o["n"] += 1
        o.setdefault("first_seen_ns", stamp_ns)
        if conf > o.get("best", -1.0):
            o["best"], o["seen_from"] = conf, camera
        if conf >= self.th_o:
            o.setdefault("verified_ns", stamp_ns)

    def fill(self, msg):
        shown = [(i, o) for i, o in sorted(self.objects.items()) if o["n"] >= MIN_OBSERVATIONS]
        shown = shown[: m.MAX_OBJECTS]
        msg.n_objects, msg.version = len(shown), self.version
        for slot, (i, o) in zip(msg.objects, shown):
            p = o["sum"] / o["weight"]
            slot.id, slot.class_id, slot.n_observations = i, o["class"], o["n"]
            slot.position_m[:] = p.tolist()
            slot.best_confidence, slot.first_confidence = o["best"], o["first"]
            flags = m.ObjectFlags(0)
            if o["first"] < self.th_o:
                flags |= m.ObjectFlags.LOW_CONFIDENCE
            if "verified_ns" in o:
                flags |= m.ObjectFlags.VERIFIED
                slot.verified_ns = o["verified_ns"]
            slot.flags = flags
            slot.seen_from_rad = math.atan2(o["seen_from"][1] - p[1], o["seen_from"][0] - p[0])
            slot.first_seen_ns = o["first_seen_ns"]


def main():
    stage = Stage()
    detector = InstanceDetector(stage.args.load_config())
    frames_in, poses_in, odometry_in = stage.input(m.DEPTH), stage.input(m.POSE_ESTIMATE), stage.input(m.ODOMETRY)
    objects_out = stage.output(m.OBJECTS)
    stage.ready()

    def step(tick):
        for o in odometry_in.take(tick):
            detector.odometry[o.header.stamp_ns] = (o.pose.x_m, o.pose.y_m, o.pose.yaw_rad)
        for stamp in sorted(detector.odometry)[:-ODOMETRY_KEPT]:
            del detector.odometry[stamp]
        for p in poses_in.take(tick):
            detector.estimate = (p.header.stamp_ns, (p.pose.x_m, p.pose.y_m, p.pose.yaw_rad))
        changed, source_ns = False, None
        for frame in frames_in.take(tick):
            robot = detector.pose_at(frame.header.stamp_ns)
            if robot is None:
                continue
            for detection in detector.detect(frame, robot):
                detector.observe(detection, frame, frame.header.stamp_ns)
                changed = True
            source_ns = frame.header.source_ns
        if changed:
            detector.version += 1
            objects_out.publish(tick, detector.fill, source_ns=source_ns)

    stage.run(step)


if __name__ == "__main__":
    main()
