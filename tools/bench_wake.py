#!/usr/bin/env python3
"""What a message costs on this machine when the processes were idle before it, against back to back: the part of
every latency figure of the README (``make bench-vph``'s floor, ``make bench-stack``) that belongs to the machine.

Two measurements, each ``--count`` times, alternately with no pause (back to back) and after ``--idle`` seconds of
sleep (the scan period of the paper's laser: what every node of a stack does between two scans):

- a pipe round trip between two Python processes (``multiprocessing.Pipe``, 100 bytes each way), wall time;
- one ``publish`` of a ``/vph/status`` message (the ``DiagnosticArray`` vph_node publishes on every scan) to a
  subscriber in another process over DDS (an isolated domain on the loopback profile, as the stack runs), wall and
  thread CPU time of the call in the publisher.

Prints p50 / p99 [µs] for each. Asserts nothing. Usage: ``.venv/bin/python tools/bench_wake.py [--count 300]
[--idle 0.05]``.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import subprocess
import sys
import time

import numpy as np

SUBSCRIBER = """
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from vphmpc_ros.ros.executor import node_executor, spin_until_shutdown
rclpy.init()
node = rclpy.create_node('bench_wake_subscriber')
node.create_subscription(DiagnosticArray, 'vph/status', lambda _msg: None, 10)
executor = node_executor()
executor.add_node(node)
try:
    spin_until_shutdown(executor)
except KeyboardInterrupt:
    pass
"""


def percentiles_us(samples) -> str:
    """'p50 … µs  p99 … µs' of durations [s]."""
    values = np.asarray(samples) * 1e6
    return f'p50 {np.percentile(values, 50):7.0f} µs  p99 {np.percentile(values, 99):7.0f} µs'


def _echo(connection) -> None:
    while message := connection.recv_bytes():
        connection.send_bytes(message)


def pipe_round_trips(count: int, idle: float) -> tuple[list[float], list[float]]:
    """(back to back, after ``idle`` [s]) round-trip times [s] of a pipe between two processes."""
    ours, theirs = multiprocessing.Pipe()
    child = multiprocessing.Process(target=_echo, args=(theirs,))
    child.start()
    times: tuple[list[float], list[float]] = ([], [])
    try:
        for k in range(2 * count):
            after_idle = k % 2
            if after_idle:
                time.sleep(idle)
            began = time.perf_counter()
            ours.send_bytes(b'x' * 100)
            ours.recv_bytes()
            times[after_idle].append(time.perf_counter() - began)
    finally:
        ours.send_bytes(b'')
        child.join()
    return times


def dds_publishes(count: int, idle: float, env: dict) -> tuple[list[tuple[float, float]], list[tuple[float, float]]]:
    """(back to back, after ``idle`` [s]) (wall, thread CPU) [s] of one publish to a subscriber in another process."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context

    from vphmpc_ros.core.status import VphState, VphStatusReport
    from vphmpc_ros.ros.conversions import vph_status_to_msg

    child = subprocess.Popen([sys.executable, '-c', SUBSCRIBER], env=env)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_wake', context=context)
    times: tuple[list[tuple[float, float]], list[tuple[float, float]]] = ([], [])
    try:
        publisher = node.create_publisher(DiagnosticArray, 'vph/status', 10)
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0:
            if time.monotonic() > deadline or child.poll() is not None:
                raise RuntimeError('the subscriber process did not come up')
            time.sleep(0.05)
        time.sleep(0.5)  # the match on both sides
        report = VphStatusReport(VphState.OK, 1.0, free_distance=3.0, goal_distance=5.0, desired_heading=0.1)
        message = vph_status_to_msg(report, node.get_clock().now().to_msg())
        for k in range(2 * count):
            after_idle = k % 2
            if after_idle:
                time.sleep(idle)
            wall, cpu = time.perf_counter(), time.thread_time()
            publisher.publish(message)
            times[after_idle].append((time.perf_counter() - wall, time.thread_time() - cpu))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        child.terminate()
        child.wait()
    return times


def main(argv: list[str] | None = None) -> int:
    """Run both measurements and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=300, help='samples of each kind (>= 100)')
    parser.add_argument('--idle', type=float, default=0.05, help='[s] sleep before each idle sample')
    args = parser.parse_args(argv)
    if args.count < 100 or not (math.isfinite(args.idle) and args.idle > 0.0):
        parser.error('--count must be >= 100 and --idle > 0')
    from vphmpc_ros.ros.env import isolated_env, reserve_domain

    reservation = reserve_domain()
    env = isolated_env(reservation.domain_id)
    os.environ.update(env)  # this process too, before rclpy loads
    try:
        hot, idle = pipe_round_trips(args.count, args.idle)
        print(f'pipe round trip, back to back:         {percentiles_us(hot)}')
        print(f'pipe round trip, after {args.idle * 1e3:g} ms idle:   {percentiles_us(idle)}')
        hot_dds, idle_dds = dds_publishes(args.count, args.idle, env)
        for label, samples in (('back to back', hot_dds), (f'after {args.idle * 1e3:g} ms idle', idle_dds)):
            wall, cpu = zip(*samples)
            print(f'DDS publish, {label}: wall {percentiles_us(wall)} | cpu {percentiles_us(cpu)}')
    finally:
        reservation.release()
    return 0


if __name__ == '__main__':
    sys.exit(main())
