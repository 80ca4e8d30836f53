#!/usr/bin/python3
"""Load generator and probe for scripts/soak.sh (runs inside its ROS environment).

While rosbag plays a looping 30 Hz bag into air_hloc_node, this: records the wall time of
every image and of every ~result (delay image -> result, frames without a result), calls
~relocalise from two threads (empty image: the next frame; some with a k override), sends
a burst of bad frames every minute (wrong encoding, wrong size, stamps jumping back),
samples the node's RSS, threads and file descriptors, and at the end interrupts the node
under load and times its shutdown. Writes a JSON summary and prints a table.
"""
import argparse
import json
import os
import signal
import struct
import sys
import threading
import time
import xmlrpc.client

import rosgraph
import rospy
from air_hloc.msg import LocalisationResult
from air_hloc.srv import Relocalise, RelocaliseRequest
from sensor_msgs.msg import Image


def percentile(values, q):
    if not values:
        return float("nan")
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100.0 * (len(s) - 1))))]


def parse_image_header(buff):
    """(stamp_ns, width, height, encoding) of a serialised sensor_msgs/Image."""
    _, sec, nsec, n = struct.unpack_from("<IIII", buff, 0)
    pos = 16 + n
    height, width, n = struct.unpack_from("<III", buff, pos)
    encoding = bytes(buff[pos + 12:pos + 12 + n]).decode("ascii", "replace")
    return sec * 10**9 + nsec, width, height, encoding


def proc_sample(pid):
    with open(f"/proc/{pid}/status") as f:
        fields = dict(line.split(":", 1) for line in f if ":" in line)
    rss_kib = int(fields["VmRSS"].split()[0])
    threads = int(fields["Threads"])
    fds = len(os.listdir(f"/proc/{pid}/fd"))
    return rss_kib, threads, fds


class Soak:
    def __init__(self, args):
        self.args = args
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.pending = {}  # image stamp -> wall time received
        self.bad_stamps = set()
        self.frames = 0
        self.dropped = 0
        self.delays = []  # wall s, image received -> result received
        self.delay_ms_field = []
        self.results = 0
        self.successes = 0
        self.service = []  # (k, latency s, success, message)
        self.service_errors = []
        self.samples = []  # (t, rss KiB, threads, fds)
        self.bursts = 0
        self.t0 = time.time()

    # --- probes --------------------------------------------------------------------------
    def on_image(self, msg):
        now = time.time()
        stamp, width, height, encoding = parse_image_header(msg._buff)
        with self.lock:
            if stamp in self.bad_stamps or width != self.args.width or encoding != "bgr8":
                return
            self.frames += 1
            if stamp in self.pending:  # the bag looped before this one got a result
                self.dropped += 1
            self.pending[stamp] = now
            # Frames that never got a result (dropped while the worker was busy).
            for s in [s for s, t in self.pending.items() if now - t > 10.0]:
                del self.pending[s]
                self.dropped += 1

    def on_result(self, msg):
        now = time.time()
        stamp = msg.header.stamp.to_nsec()
        with self.lock:
            self.results += 1
            self.successes += bool(msg.success)
            t = self.pending.pop(stamp, None)
            if t is not None and now - self.t0 > self.args.warmup:
                self.delays.append(now - t)
                self.delay_ms_field.append(msg.delay_ms)

    def sampler(self, pid):
        while not self.stop.is_set():
            try:
                rss, threads, fds = proc_sample(pid)
                with self.lock:
                    self.samples.append((time.time() - self.t0, rss, threads, fds))
            except OSError:
                return
            self.stop.wait(5.0)

    # --- load --------------------------------------------------------------------------
    def caller(self, ks):
        proxy = rospy.ServiceProxy(self.args.node + "/relocalise", Relocalise)
        i = 0
        while not self.stop.is_set():
            k = ks[i % len(ks)]
            i += 1
            request = RelocaliseRequest(k=k, apply_correction=(i % 2 == 0))
            start = time.time()
            try:
                response = proxy(request)
                with self.lock:
                    self.service.append((k, time.time() - start, response.success,
                                         response.message[:80]))
            except (rospy.ServiceException, rospy.ROSException) as e:
                with self.lock:
                    self.service_errors.append((k, time.time() - start, str(e)[:120]))
                self.stop.wait(1.0)
            self.stop.wait(0.5)

    def burst(self, publisher, last_stamp):
        """10 frames each: 32FC1, 320x240 bgr8, and bgr8 stamped 100 s before the bag."""
        w, h = self.args.width, self.args.height
        now = rospy.Time.now()
        back = rospy.Time(max(0.0, now.to_sec() - 100.0))
        frames = []
        for i in range(10):
            frames.append(Image(height=h, width=w, encoding="32FC1", step=4 * w,
                                data=bytes(4 * w * h)))
            frames.append(Image(height=240, width=320, encoding="bgr8", step=960,
                                data=bytes(960 * 240)))
            stamp = rospy.Time(back.secs, back.nsecs + i)
            with self.lock:
                self.bad_stamps.add(stamp.to_nsec())
            frames.append(Image(height=h, width=w, encoding="bgr8", step=3 * w,
                                data=bytes(3 * w * h)))
            frames[-1].header.stamp = stamp
        for f in frames:
            f.header.frame_id = f.header.frame_id or "camera_optical"
            if f.header.stamp.is_zero():
                f.header.stamp = now
            publisher.publish(f)
            time.sleep(0.01)
        self.bursts += 1


def node_pid(node):
    master = rosgraph.Master("/soak_driver")
    uri = master.lookupNode(node)
    code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/soak_driver")
    return int(pid)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--node", default="/air_hloc")
    p.add_argument("--image-topic", default="/camera/image_raw")
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--warmup", type=float, default=60.0, help="s before the start sample")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--out", required=True, help="JSON summary")
    args = p.parse_args()

    rospy.init_node("soak_driver", disable_signals=True)
    soak = Soak(args)
    pid = node_pid(args.node)
    rospy.Subscriber(args.image_topic, rospy.AnyMsg, soak.on_image, queue_size=100,
                     buff_size=2**24)
    rospy.Subscriber(args.node + "/result", LocalisationResult, soak.on_result, queue_size=100)
    bad = rospy.Publisher(args.image_topic, Image, queue_size=40)
    threads = [threading.Thread(target=soak.sampler, args=(pid,), daemon=True),
               threading.Thread(target=soak.caller, args=([0, 3],), daemon=True),
               threading.Thread(target=soak.caller, args=([0, 25, 2**32 - 1],), daemon=True)]
    for t in threads:
        t.start()
    end = soak.t0 + 60.0 * args.minutes
    next_burst = soak.t0 + 30.0
    while time.time() < end:
        if time.time() >= next_burst:
            soak.burst(bad, None)
            next_burst += 60.0
        time.sleep(0.2)

    # Shutdown under load: the bag and the service callers keep going.
    with soak.lock:
        end_sample = soak.samples[-1] if soak.samples else None
    start = time.time()
    os.kill(pid, signal.SIGINT)
    exited = False
    while not exited and time.time() - start < 30.0:
        try:
            with open(f"/proc/{pid}/stat") as f:
                exited = f.read().split(")")[-1].split()[0] == "Z"  # awaiting roslaunch
        except OSError:
            exited = True
        if not exited:
            time.sleep(0.02)
    shutdown_s = time.time() - start
    soak.stop.set()

    with soak.lock:
        after = [s for s in soak.samples if s[0] >= args.warmup]
        first = after[0] if after else (soak.samples[0] if soak.samples else None)
        latency = [s[1] for s in soak.service]
        by_k = {}
        for k, lat, ok, _ in soak.service:
            by_k.setdefault(str(k), []).append(lat)
        summary = {
            "minutes": args.minutes,
            "warmup_s": args.warmup,
            "frames": soak.frames,
            "results": soak.results,
            "successes": soak.successes,
            "dropped_frames": soak.dropped + len(soak.pending),
            "delay_wall_ms": {q: 1000 * percentile(soak.delays, q) for q in (50, 95, 99)},
            "delay_ms_field": {q: percentile(soak.delay_ms_field, q) for q in (50, 95, 99)},
            "service_calls": len(soak.service),
            "service_successes": sum(1 for s in soak.service if s[2]),
            "service_errors": len(soak.service_errors),
            "service_error_examples": soak.service_errors[:3],
            "service_latency_ms": {q: 1000 * percentile(latency, q) for q in (50, 95, 99)},
            "service_latency_max_ms": 1000 * max(latency) if latency else float("nan"),
            "service_latency_p50_ms_by_k": {k: 1000 * percentile(v, 50) for k, v in by_k.items()},
            "bad_frame_bursts": soak.bursts,
            "start_sample": first,
            "end_sample": end_sample,
            "shutdown_s": shutdown_s,
            "node_exited": exited,
        }
    if first and end_sample:
        summary["growth_percent"] = {
            name: 100.0 * (end_sample[i] - first[i]) / first[i]
            for i, name in ((1, "rss"), (2, "threads"), (3, "fds"))}
    with open(args.out, "w") as f:
        json.dump(summary, f, indent=2)
    json.dump(summary, sys.stdout, indent=2)
    print()
    rospy.signal_shutdown("done")
    ok = (summary.get("growth_percent") and
          all(v < 5.0 for v in summary["growth_percent"].values()) and exited and
          shutdown_s < 15.0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
