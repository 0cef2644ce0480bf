"""calbench-sim refuses bench configs it cannot hold, by message and exit status, never by a
crash: nesting deeper than 64 levels (nlohmann's recursive serializer overflowed the stack
writing the ready file), a number beyond the range of a double."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import simharness  # noqa: E402


def run_sim(text):
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.json")
        with open(path, "w") as f:
            f.write(text)
        r = subprocess.run([simharness.SIM, "--config", path, "--ready-file",
                            os.path.join(d, "ready.json")],
                           capture_output=True, text=True, timeout=20)
        return path, r, os.path.exists(os.path.join(d, "ready.json"))


class ConfigInput(unittest.TestCase):
    def test_deeply_nested_user_key_is_refused_not_a_crash(self):
        text = json.dumps(simharness.sim_bench_config())
        depth = 200000
        text = text[:-1] + ', "user": ' + "[" * depth + "]" * depth + "}"
        path, r, ready = run_sim(text)
        self.assertEqual(r.returncode, 1, r.stderr[-2000:])  # not -11 (SIGSEGV)
        self.assertIn(path + ":", r.stderr)
        self.assertIn("nesting deeper than 64 levels", r.stderr)
        self.assertFalse(ready)

    def test_number_overflow_is_refused_with_its_pointer(self):
        config = simharness.sim_bench_config()
        text = json.dumps(config).replace('"time_scale": 0.01', '"time_scale": 1e400')
        path, r, ready = run_sim(text)
        self.assertEqual(r.returncode, 1, r.stderr[-2000:])
        self.assertIn(path + ": /time_scale: ", r.stderr)
        self.assertIn("number overflow", r.stderr)
        self.assertFalse(ready)


if __name__ == "__main__":
    unittest.main(verbosity=2)
