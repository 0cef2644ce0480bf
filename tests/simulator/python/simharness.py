"""Starts the real calbench-sim for a test and stops it by its pid.

The bench config asks for port 0 (and /dev/ptmx for pseudo-terminals); the simulator writes
the bound URIs to --ready-file, which is read back here. Runs under /usr/bin/python3 (Debian's
pymodbus and pyserial live there, not in the pyenv python3 on PATH).
"""
import json
import os
import signal
import subprocess
import tempfile
import time
import urllib.parse

SIM = os.environ.get("CALBENCH_SIM", "build/bin/calbench-sim")
SOURCE_DIR = os.environ.get("CALBENCH_SOURCE_DIR", ".")


def sim_bench_config():
    with open(os.path.join(SOURCE_DIR, "config", "sim-bench.json")) as f:
        return json.load(f)


class Sim:
    def __init__(self, config, args=(), faults=None, ready_timeout_s=10.0):
        self.dir = tempfile.TemporaryDirectory(prefix="calbench-sim-test-")
        self.config_path = os.path.join(self.dir.name, "bench.json")
        self.ready_path = os.path.join(self.dir.name, "ready.json")
        self.log_path = os.path.join(self.dir.name, "sim.log")
        with open(self.config_path, "w") as f:
            json.dump(config, f)
        cmd = [SIM, "--config", self.config_path, "--ready-file", self.ready_path]
        if faults is not None:
            faults_path = os.path.join(self.dir.name, "faults.json")
            with open(faults_path, "w") as f:
                json.dump({"faults": faults}, f)
            cmd += ["--faults", faults_path]
        cmd += list(args)
        self.log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, stderr=self.log, stdout=subprocess.DEVNULL)
        deadline = time.monotonic() + ready_timeout_s
        # The ready file appears atomically (rename), so existence means complete.
        while not os.path.exists(self.ready_path):
            if self.proc.poll() is not None:
                message = "calbench-sim exited with %d:\n%s" % (self.proc.returncode, self.log_text())
                self.__exit__(None, None, None)
                raise RuntimeError(message)
            if time.monotonic() > deadline:
                message = "calbench-sim not ready after %.0f s:\n%s" % (ready_timeout_s, self.log_text())
                self.__exit__(None, None, None)
                raise RuntimeError(message)
            time.sleep(0.01)
        with open(self.ready_path) as f:
            self.ready = json.load(f)

    def log_text(self):
        self.log.flush()
        with open(self.log_path) as f:
            return f.read()

    def endpoint(self, name):
        for item in self.ready["stages"] + self.ready["meters"]:
            if item["name"] == name:
                return item["endpoint"]
        raise KeyError(name)

    def tcp_address(self, name):
        uri = urllib.parse.urlsplit(self.endpoint(name) if name != "control" else self.ready["simulation"]["control"])
        return uri.hostname, uri.port

    def unit(self, name):
        return int(urllib.parse.parse_qs(urllib.parse.urlsplit(self.endpoint(name)).query)["unit"][0])

    def device(self, name):
        return urllib.parse.urlsplit(self.endpoint(name)).path

    def stop(self):
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.log.close()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        self.dir.cleanup()


class Control:
    """The simulator's control endpoint: one JSON object per line each way."""

    def __init__(self, sim):
        import socket
        self.sock = socket.create_connection(sim.tcp_address("control"), timeout=5)
        self.file = self.sock.makefile("rwb")

    def call(self, **request):
        self.file.write((json.dumps(request) + "\n").encode())
        self.file.flush()
        return json.loads(self.file.readline())

    def close(self):
        self.file.close()
        self.sock.close()
