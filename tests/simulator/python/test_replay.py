"""--replay: the meters answer with a recorded run's samples at the recorded positions."""
import json
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import simharness  # noqa: E402
from test_faults import RawModbus, RawScpi  # noqa: E402


def fmt(v):
    return ("%+.8E" % v).encode()


class Replay(unittest.TestCase):
    def setUp(self):
        self.run_dir = tempfile.TemporaryDirectory(prefix="calbench-run-")
        self.samples = {}
        records = [{"type": "run_started", "id": "r1"}]
        meters = {"u_x": "dmm-x", "u_y": "dmm-y", "u_z": "dmm-z"}
        for position, sweep in enumerate([0.0, 10.0, 20.0]):
            channels = {}
            for k, (channel, meter) in enumerate(meters.items()):
                values = [8.0 + k + sweep / 100 + i * 1.23456e-5 for i in range(3)]
                self.samples[(meter, sweep)] = values
                channels[channel] = {"meter": meter, "samples_v": values}
                if position == 2 and meter == "dmm-z":
                    channels[channel]["overloads"] = 1  # journaled apart from the values
            if position == 1:  # the first READ? of dmm-x timed out there, the retry worked
                records.append({"type": "fault", "step": 3, "position": position,
                                "instrument": "dmm-x", "command": "READ?", "error": "timeout",
                                "attempt": 1})
            records.append({"type": "reading", "step": 3, "position": position, "axis": "Z",
                            "angle_deg": sweep, "sweep_deg": sweep, "index_deg": 0.0,
                            "channels": channels, "time_s": 1.5 * position})
        with open(os.path.join(self.run_dir.name, "journal.jsonl"), "w") as f:
            for r in records:
                f.write(json.dumps(r) + "\n")
            f.write('{"type": "reading", "step": 3, "posi')  # torn last line: dropped
        config = simharness.sim_bench_config()
        config["time_scale"] = 0
        self.sim = simharness.Sim(config, args=["--replay", self.run_dir.name])
        self.stage = RawModbus(self.sim.tcp_address("sweep"), 1)
        self.index = RawModbus(self.sim.tcp_address("index"), 2)
        self.meters = {m: RawScpi(self.sim.tcp_address(m)) for m in ("dmm-x", "dmm-y", "dmm-z")}
        for m in self.meters.values():
            m.ask("SAMP:COUN 3")
        self.stage.command(2)
        self.index.command(2)

    def tearDown(self):
        for m in self.meters.values():
            m.close()
        self.stage.close()
        self.index.close()
        self.sim.__exit__(None, None, None)
        self.run_dir.cleanup()

    def expected(self, meter, sweep):
        return b",".join(fmt(v) for v in self.samples[(meter, sweep)]) + b"\n"

    def test_recorded_samples_and_faults_come_back_in_order(self):
        for m in ("dmm-x", "dmm-y", "dmm-z"):
            self.assertEqual(self.meters[m].ask("READ?"), self.expected(m, 0.0))
        self.stage.move(10000)
        # Attempt 1: dmm-x timed out (recorded), the other meters measured too.
        self.assertEqual(self.meters["dmm-y"].ask("READ?"), self.expected("dmm-y", 10.0))
        self.assertEqual(self.meters["dmm-x"].ask("READ?"), b"")  # the recorded timeout
        # Attempt 2, the retry: every meter answers, with the recorded samples again.
        self.assertEqual(self.meters["dmm-y"].ask("READ?"), self.expected("dmm-y", 10.0))
        self.assertEqual(self.meters["dmm-x"].ask("READ?"), self.expected("dmm-x", 10.0))
        self.stage.move(20000)
        self.meters["dmm-z"].ask("SAMP:COUN 4")
        self.assertEqual(self.meters["dmm-z"].ask("READ?"),
                         self.expected("dmm-z", 20.0)[:-1] + b",+9.90000000E+37\n")
        self.assertIn("torn last line dropped", self.sim.log_text())

    def test_a_position_never_recorded_gets_no_reply_and_a_clear_error(self):
        self.stage.move(25000)
        self.assertEqual(self.meters["dmm-x"].ask("READ?"), b"")
        self.assertIn("no recorded position there", self.sim.log_text())
        # More samples than were recorded at a position: no reply either, never invented data.
        self.stage.move(0)
        self.meters["dmm-y"].ask("SAMP:COUN 4")
        self.assertEqual(self.meters["dmm-y"].ask("READ?"), b"")
        self.assertIn("asked for 4 samples, 3 recorded remain", self.sim.log_text())
        # The samples were not consumed by the refused request.
        self.meters["dmm-y"].ask("SAMP:COUN 3")
        self.assertEqual(self.meters["dmm-y"].ask("READ?"), self.expected("dmm-y", 0.0))


if __name__ == "__main__":
    unittest.main(verbosity=2)
