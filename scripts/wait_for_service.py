#!/usr/bin/python3
"""Waits until ROS services exist, then runs a command in its place.

Used as a launch-prefix so that `rosbag play` starts only once air_hloc_node has loaded its
map (the node advertises ~relocalise when it is ready):

    wait_for_service.py /air_hloc/relocalise 120 -- /usr/lib/rosbag/play ...

SERVICE may be a comma-separated list (e.g. the node and a test's checker).
"""
import os
import sys
import time

import rosgraph.masterapi


def main():
    if len(sys.argv) < 4 or '--' not in sys.argv:
        sys.stderr.write('usage: wait_for_service.py SERVICE[,SERVICE...] TIMEOUT_S -- COMMAND...\n')
        return 2
    split = sys.argv.index('--')
    services, timeout = sys.argv[1].split(','), float(sys.argv[2])
    command = sys.argv[split + 1:]
    master = rosgraph.masterapi.Master('/wait_for_service')
    deadline = time.time() + timeout
    waiting = [s for s in services if s]
    while waiting:
        try:
            master.lookupService(waiting[0])
            waiting.pop(0)
            continue
        except (rosgraph.masterapi.Error, rosgraph.masterapi.Failure, OSError):
            pass
        if time.time() > deadline:
            sys.stderr.write('wait_for_service.py: %s did not appear within %.0f s\n' %
                             (', '.join(waiting), timeout))
            return 1
        time.sleep(0.2)
    os.execvp(command[0], command)


if __name__ == '__main__':
    sys.exit(main())
