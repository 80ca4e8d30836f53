#!/usr/bin/python3
"""Reports how well air_hloc_node corrected a drifting VIO during a bag replay.

Reads a bag recorded during the replay (launch/replay.launch record:=FILE records /tf,
/tf_static, the node's ~result and the ground truth) and, at every ground-truth frame,
looks up the corrected camera pose map->odom->base_link->camera_optical through the
recorded tf, the way a tf2 client would (interpolating between samples), and the VIO's
own odom->camera_optical. Prints the localised fraction, corrected vs VIO error (median,
p95, max) and the computation delay (median, p95); --json writes the same numbers.
With ~pose recorded it also reports how honest its covariance is: the fraction of
published poses inside their own 95 % ellipsoid (NEES against chi-square, 6 DoF), against
the ground truth of --base-frame (or the camera when ~pose is the camera's).

Needs only rosbag (messages are decoded from the definitions stored in the bag).

    replay_report.py --bag record.bag [--ground-truth replay.ground_truth.csv] [--json out.json]
"""
import argparse
import bisect
import json
import math
import sys

import numpy as np
import rosbag


def quat_to_matrix(x, y, z, w):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def slerp(q0, q1, s):
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    dot = float(np.dot(q0, q1))
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)


def rigid(q, t):
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(*q)
    m[:3, 3] = t
    return m


class TfHistory:
    """parent_from_child samples per child frame, looked up like tf2 (no extrapolation)."""

    def __init__(self):
        self.dynamic = {}  # child -> (parent, [stamps], [(q, t)])
        self.static = {}   # child -> (parent, 4x4)

    def add(self, transform, static):
        child = transform.child_frame_id.lstrip('/')
        parent = transform.header.frame_id.lstrip('/')
        r, t = transform.transform.rotation, transform.transform.translation
        q, p = (r.x, r.y, r.z, r.w), (t.x, t.y, t.z)
        if static:
            self.static[child] = (parent, rigid(q, p))
            return
        _, stamps, values = self.dynamic.setdefault(child, (parent, [], []))
        stamp = transform.header.stamp.to_sec()
        i = bisect.bisect_left(stamps, stamp)
        if i < len(stamps) and stamps[i] == stamp:
            values[i] = (q, p)
        else:
            stamps.insert(i, stamp)
            values.insert(i, (q, p))

    def parent_from_child(self, child, stamp):
        if child in self.static:
            return self.static[child]
        if child not in self.dynamic:
            return None, None
        parent, stamps, values = self.dynamic[child]
        if not stamps or stamp < stamps[0] - 1e-9 or stamp > stamps[-1] + 1e-9:
            return parent, None
        i = bisect.bisect_left(stamps, stamp - 1e-9)
        if abs(stamps[i] - stamp) <= 1e-9 or i == 0:
            q, p = values[i]
            return parent, rigid(q, p)
        t0, t1 = stamps[i - 1], stamps[i]
        s = (stamp - t0) / (t1 - t0)
        (q0, p0), (q1, p1) = values[i - 1], values[i]
        return parent, rigid(slerp(q0, q1, s), (1 - s) * np.array(p0) + s * np.array(p1))

    def parent_of(self, child):
        if child in self.static:
            return self.static[child][0]
        if child in self.dynamic:
            return self.dynamic[child][0]
        return None

    def lookup(self, target, source, stamp):
        """target_from_source at stamp, or None; goes through the lowest common ancestor
        only, as tf2 does (so odom->camera needs no map->odom)."""
        def ancestors(frame):
            chain = [frame]
            while len(chain) < 64:
                parent = self.parent_of(chain[-1])
                if parent is None:
                    break
                chain.append(parent)
            return chain
        up_s, up_t = ancestors(source), ancestors(target)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            return None

        def ancestor_from(frame):
            m = np.eye(4)
            while frame != common:
                parent, pm = self.parent_from_child(frame, stamp)
                if pm is None:
                    return None
                m = pm @ m
                frame = parent
            return m
        common_from_source = ancestor_from(source)
        common_from_target = ancestor_from(target)
        if common_from_source is None or common_from_target is None:
            return None
        return np.linalg.inv(common_from_target) @ common_from_source


def errors(estimate, truth):
    dp = float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3]))
    r = estimate[:3, :3].T @ truth[:3, :3]
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2))))
    return dp, angle


def stats(values):
    if not values:
        return {'median': float('nan'), 'p95': float('nan'), 'max': float('nan'), 'n': 0}
    v = np.asarray(values, float)
    return {'median': float(np.median(v)), 'p95': float(np.percentile(v, 95)),
            'max': float(np.max(v)), 'n': len(v)}


CHI2_6DOF_95 = 12.591587  # chi-square quantile, 6 degrees of freedom, p = 0.95


def rotation_log(r):
    """Axis-angle vector of a rotation matrix."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1) / 2)))
    if angle < 1e-12:
        return np.zeros(3)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if math.pi - angle < 1e-6:  # axis from the symmetric part
        axis = np.sqrt(np.maximum(0, (np.diag(r) + 1) / 2)) * np.sign(w + 1e-300)
        return angle * axis
    return angle / (2 * math.sin(angle)) * w


def nees(pose_msg, truth):
    """e^T C^-1 e of a PoseWithCovarianceStamped against the true pose (REP-103 order:
    position, then rotation about the fixed axes of the map)."""
    p, q = pose_msg.pose.pose.position, pose_msg.pose.pose.orientation
    est = rigid((q.x, q.y, q.z, q.w), (p.x, p.y, p.z))
    e = np.concatenate([est[:3, 3] - truth[:3, 3], rotation_log(est[:3, :3] @ truth[:3, :3].T)])
    c = np.asarray(pose_msg.pose.covariance, float).reshape(6, 6)
    try:
        return float(e @ np.linalg.solve(c, e))
    except np.linalg.LinAlgError:
        return float('inf')


def read_ground_truth_csv(path):
    truth = []
    with open(path) as f:
        for line in f:
            if not line.strip() or line.startswith('#'):
                continue
            c = line.strip().split(',')
            tx, ty, tz, qx, qy, qz, qw = (float(v) for v in c[3:10])
            truth.append((float(c[0]), rigid((qx, qy, qz, qw), (tx, ty, tz))))
    return truth


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--bag', required=True, help='bag recorded during the replay')
    ap.add_argument('--ground-truth', help='side CSV from air_hloc_make_bag (default: the '
                    '/ground_truth/camera_pose topic in the recorded bag)')
    ap.add_argument('--node', default='/air_hloc')
    ap.add_argument('--map-frame', default='map')
    ap.add_argument('--odom-frame', default='odom')
    ap.add_argument('--camera-frame', default='camera_optical')
    ap.add_argument('--base-frame', default='base_link',
                    help='frame of ~pose (the node\'s base_frame; "" for the camera)')
    ap.add_argument('--json', help='also write the numbers here')
    args = ap.parse_args()

    tf = TfHistory()
    results, truth_topic, poses = [], [], []
    with rosbag.Bag(args.bag) as bag:
        for topic, msg, _ in bag.read_messages(
                topics=['/tf', '/tf_static', args.node + '/result', args.node + '/pose',
                        '/ground_truth/camera_pose']):
            if topic == args.node + '/pose':
                poses.append(msg)
            elif topic in ('/tf', '/tf_static'):
                for t in msg.transforms:
                    tf.add(t, topic == '/tf_static')
            elif topic == '/ground_truth/camera_pose':
                p, q = msg.pose.position, msg.pose.orientation
                truth_topic.append((msg.header.stamp.to_sec(),
                                    rigid((q.x, q.y, q.z, q.w), (p.x, p.y, p.z))))
            else:
                results.append(msg)
    truth = read_ground_truth_csv(args.ground_truth) if args.ground_truth else truth_topic
    if not truth:
        sys.exit('replay_report.py: no ground truth (give --ground-truth or record '
                 '/ground_truth/camera_pose)')

    corrected_p, corrected_r, vio_p, vio_r = [], [], [], []
    for stamp, map_from_camera in truth:
        est = tf.lookup(args.map_frame, args.camera_frame, stamp)
        if est is not None:
            dp, dr = errors(est, map_from_camera)
            corrected_p.append(dp)
            corrected_r.append(dr)
        vio = tf.lookup(args.odom_frame, args.camera_frame, stamp)
        if vio is not None:  # the simulated VIO starts at the true pose: odom = map there
            dp, dr = errors(vio, map_from_camera)
            vio_p.append(dp)
            vio_r.append(dr)

    truth_at = {round(s, 6): m for s, m in truth}
    pose_nees = []
    for msg in poses:
        map_from_camera = truth_at.get(round(msg.header.stamp.to_sec(), 6))
        if map_from_camera is None:
            continue
        camera_from_base = np.eye(4)
        if args.base_frame:
            camera_from_base = tf.lookup(args.camera_frame, args.base_frame,
                                         msg.header.stamp.to_sec())
            if camera_from_base is None:
                continue
        pose_nees.append(nees(msg, map_from_camera @ camera_from_base))

    truth_stamps = {round(s, 6) for s, _ in truth}
    frame_results = [r for r in results if round(r.header.stamp.to_sec(), 6) in truth_stamps]
    localised = [r for r in frame_results if r.success]
    # The accepted frames' own camera poses (~result) against the truth at their stamps.
    accepted_errors = []
    for r in frame_results:
        if getattr(r, 'status', -1) != 2:
            continue
        p, q = r.pose.pose.position, r.pose.pose.orientation
        accepted_errors.append(errors(rigid((q.x, q.y, q.z, q.w), (p.x, p.y, p.z)),
                                      truth_at[round(r.header.stamp.to_sec(), 6)]))
    report = {
        'frames': len(truth),
        'processed': len(frame_results),
        'localised': len(localised),
        'localised_fraction': len(localised) / len(truth),
        'frames_with_correction': len(corrected_p),
        'corrected_position_m': stats(corrected_p),
        'corrected_rotation_deg': stats(corrected_r),
        'vio_position_m': stats(vio_p),
        'vio_rotation_deg': stats(vio_r),
        'delay_ms': stats([r.delay_ms for r in frame_results]),
        'runtime_ms': stats([r.t_features_ms + r.t_retrieval_ms + r.t_matching_ms + r.t_pose_ms
                             for r in frame_results]),
        'mean_k_star': float(np.mean([r.k_star for r in frame_results])) if frame_results else 0,
        'mean_k': float(np.mean([r.k for r in frame_results])) if frame_results else 0,
        'status': {name: sum(1 for r in frame_results if getattr(r, 'status', -1) == code)
                   for code, name in ((0, 'rejected'), (1, 'candidate'), (2, 'accepted'))},
        'poses_published': len(pose_nees),
        'nees_inside_95': (float(np.mean([v <= CHI2_6DOF_95 for v in pose_nees]))
                           if pose_nees else float('nan')),
        'nees': stats(pose_nees),
        'covariance_valid': sum(1 for r in localised if getattr(r, 'covariance_valid', False)),
        'prior_supported': sum(1 for r in localised if getattr(r, 'prior_supported', False)),
        'accepted_within_25cm_2deg': sum(1 for dp, dr in accepted_errors
                                         if dp <= 0.25 and dr <= 2.0),
        'accepted_wrong': sum(1 for dp, dr in accepted_errors if dp > 0.5 or dr > 5.0),
    }

    def row(name, s, unit, scale=1.0):
        return '  %-28s median %8.3f %-3s  p95 %8.3f %-3s  max %8.3f %-3s  (n=%d)' % (
            name, s['median'] * scale, unit, s['p95'] * scale, unit, s['max'] * scale, unit,
            s['n'])

    print('replay report: %s' % args.bag)
    print('  frames %d, processed %d (the rest dropped while busy), localised %d: %.1f%% of '
          'frames' % (report['frames'], report['processed'], report['localised'],
                      100 * report['localised_fraction']))
    print('  frames with a map->odom correction in tf: %d' % report['frames_with_correction'])
    print(row('corrected position error', report['corrected_position_m'], 'cm', 100))
    print(row('VIO position error', report['vio_position_m'], 'cm', 100))
    print(row('corrected rotation error', report['corrected_rotation_deg'], 'deg'))
    print(row('VIO rotation error', report['vio_rotation_deg'], 'deg'))
    print(row('computation delay', report['delay_ms'], 'ms'))
    print(row('pipeline runtime', report['runtime_ms'], 'ms'))
    print('  mean k* %.2f of k %.2f' % (report['mean_k_star'], report['mean_k']))
    st = report['status']
    print('  gate: %d accepted, %d candidates, %d rejected; %d of %d localised with a valid '
          'covariance' % (st['accepted'], st['candidate'], st['rejected'],
                          report['covariance_valid'], report['localised']))
    print('  accepted within 0.25 m, 2 deg: %d of %d frames (%.1f%%); accepted more than 0.5 m '
          'or 5 deg off: %d; localised through the prior (prior_supported): %d' % (
              report['accepted_within_25cm_2deg'], report['frames'],
              100.0 * report['accepted_within_25cm_2deg'] / max(1, report['frames']),
              report['accepted_wrong'], report['prior_supported']))
    print('  ~pose: %d published, %.1f%% inside their 95%% ellipsoid (NEES <= %.2f, 6 DoF); '
          'NEES median %.1f, p95 %.1f' % (
              report['poses_published'], 100 * report['nees_inside_95'], CHI2_6DOF_95,
              report['nees']['median'], report['nees']['p95']))
    if args.json:
        with open(args.json + '.tmp', 'w') as f:
            json.dump(report, f, indent=2)
        import os
        os.replace(args.json + '.tmp', args.json)
    return 0


if __name__ == '__main__':
    sys.exit(main())
