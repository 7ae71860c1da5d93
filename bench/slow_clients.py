#!/usr/bin/env python3
"""Slow clients against flashmat-server, for docs/benchmarks.md (issue 18's scenarios).

Starts build/server/flashmat-server on 127.0.0.1 (a free port, a temporary database, the fake
engine, the default 64 HTTP threads) and runs bounded phases, each with a health check
(GET /healthz, fresh connection, 4 s client timeout) every second:
  baseline   nothing else
  slowloris  70 connections sending one header line every 5 s
  slow-body  70 uploads declaring 100 kB and sending 1 byte every 5 s
  keep-alive 100 keep-alive clients polling /healthz every 1.5 s
  all        the three at once
and prints, per phase, how many checks answered 200 within 1 s and the latency p50 / max.
Loopback only; every phase, thread and socket is bounded in time and cleaned up on exit.

usage: bench/slow_clients.py [BUILD]      (BUILD defaults to build; PHASE_S=20 per phase)
"""
import http.client
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "build"))
PHASE_S = float(os.environ.get("PHASE_S", "20"))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def connect(port):
    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.setblocking(False)
    return s


def dribble(port, stop, count, head, drip, interval):
    """count connections: send head, then drip every interval, reconnecting when dropped."""
    conns = []
    for _ in range(count):
        try:
            c = connect(port)
            c.send(head)
            conns.append(c)
        except OSError:
            conns.append(None)
    while not stop.wait(interval):
        for i, c in enumerate(conns):
            try:
                if c is None:
                    raise OSError
                c.send(drip)
            except OSError:
                if c is not None:
                    c.close()
                try:
                    conns[i] = connect(port)
                    conns[i].send(head)
                except OSError:
                    conns[i] = None
    for c in conns:
        if c is not None:
            c.close()


def keep_alive_client(port, stop, interval):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    while not stop.is_set():
        try:
            conn.request("GET", "/healthz")
            conn.getresponse().read()
        except (OSError, http.client.HTTPException):
            conn.close()
            conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
        stop.wait(interval)
    conn.close()


def health(port):
    start = time.monotonic()
    try:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=4)
        conn.request("GET", "/healthz")
        status = conn.getresponse().status
        conn.close()
    except (OSError, http.client.HTTPException):
        status = 0
    return status, time.monotonic() - start


def attackers(name, port, stop):
    threads = []
    if name in ("slowloris", "all"):
        threads.append(threading.Thread(target=dribble, args=(
            port, stop, 70, b"GET /healthz HTTP/1.1\r\nHost: a\r\n", b"X-Slow: 1\r\n", 5.0)))
    if name in ("slow-body", "all"):
        threads.append(threading.Thread(target=dribble, args=(
            port, stop, 70,
            b"POST /v1/captures HTTP/1.1\r\nHost: a\r\nContent-Type: image/jpeg\r\n"
            b"Content-Length: 100000\r\n\r\n", b"x", 5.0)))
    if name in ("keep-alive", "all"):
        for _ in range(100):
            threads.append(threading.Thread(target=keep_alive_client, args=(port, stop, 1.5)))
    return threads


def main():
    server = os.path.join(BUILD, "server", "flashmat-server")
    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen([server, "--engine", "fake", "--port", str(port),
                                 "--db", os.path.join(tmp, "bench.db")],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            for _ in range(100):
                if health(port)[0] == 200:
                    break
                time.sleep(0.1)
            print(f"flashmat-server (fake engine, 64 HTTP threads), {PHASE_S:.0f} s per phase, "
                  f"{time.strftime('%Y-%m-%d')}, `bench/slow_clients.py`\n")
            print("| phase | checks | 200 within 1 s | p50 | max |")
            print("|---|---|---|---|---|")
            for name in ("baseline", "slowloris", "slow-body", "keep-alive", "all"):
                stop = threading.Event()
                threads = attackers(name, port, stop)
                for t in threads:
                    t.start()
                time.sleep(min(6.0, PHASE_S / 3))  # the attackers settle (past one drip)
                results = []
                end = time.monotonic() + PHASE_S
                while time.monotonic() < end:
                    results.append(health(port))
                    time.sleep(max(0.0, 1.0 - results[-1][1]))
                stop.set()
                for t in threads:
                    t.join(timeout=10)
                ok = sum(1 for s, t in results if s == 200 and t <= 1.0)
                lat = [t for _, t in results]
                print(f"| {name} | {len(results)} | {ok} | {statistics.median(lat) * 1000:.0f} ms "
                      f"| {max(lat) * 1000:.0f} ms |")
                time.sleep(1)
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()


if __name__ == "__main__":
    main()
