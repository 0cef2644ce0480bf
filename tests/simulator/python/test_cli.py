"""calbench-sim's command line: errors, --seed reproducibility, --time-scale in the ready file."""
import json
import os
import socket
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import simharness  # noqa: E402


def read_z(sim, n=5):
    with socket.create_connection(sim.tcp_address("dmm-z"), timeout=5) as s:
        f = s.makefile("rwb")
        f.write(b"CONF:VOLT:DC 10,1e-5;:SAMP:COUN %d\nREAD?\n" % n)
        f.flush()
        return f.readline()


class Cli(unittest.TestCase):
    def test_bad_config_names_file_pointer_and_reason(self):
        config = simharness.sim_bench_config()
        config["stages"][0]["speed_deg_per_s"] = -1
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "bad.json")
            with open(path, "w") as f:
                json.dump(config, f)
            r = subprocess.run([simharness.SIM, "--config", path], capture_output=True, text=True,
                               timeout=10)
        self.assertEqual(r.returncode, 1)
        self.assertIn(path + ": /stages/0/speed_deg_per_s: must be > 0", r.stderr)

    def test_port_in_use_is_an_error_naming_the_endpoint(self):
        with socket.socket() as busy:
            busy.bind(("127.0.0.1", 0))
            busy.listen()
            config = simharness.sim_bench_config()
            config["meters"][1]["endpoint"] = "tcp://127.0.0.1:%d" % busy.getsockname()[1]
            with self.assertRaises(RuntimeError) as e:
                simharness.Sim(config)
            self.assertIn("meter dmm-y", str(e.exception))

    def test_seed_and_time_scale_override(self):
        config = simharness.sim_bench_config()
        with simharness.Sim(config, args=["--seed", "5", "--time-scale", "0"]) as a:
            self.assertEqual(a.ready["time_scale"], 0)
            self.assertEqual(a.ready["simulation"]["seed"], 5)
            first = read_z(a)
        with simharness.Sim(config, args=["--seed", "5", "--time-scale", "0"]) as b:
            self.assertEqual(read_z(b), first)  # same seed, same requests: same readings
        with simharness.Sim(config, args=["--seed", "6", "--time-scale", "0"]) as c:
            self.assertNotEqual(read_z(c), first)


if __name__ == "__main__":
    unittest.main(verbosity=2)
