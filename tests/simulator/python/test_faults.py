"""Each fault fires when its condition says, and only then (the real calbench-sim, raw clients)."""
import json
import os
import socket
import struct
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import simharness  # noqa: E402

IDN = b"HEWLETT-PACKARD,34401A,0,11-5-2\n"


class RawScpi:
    def __init__(self, address, timeout=0.4):
        self.sock = socket.create_connection(address, timeout=timeout)
        self.buf = b""

    def ask(self, command, timeout=0.4):
        """The reply line, or the bytes received before the timeout (b"" when none)."""
        self.sock.settimeout(timeout)
        self.sock.sendall(command.encode() + b"\n")
        deadline = time.monotonic() + timeout
        while b"\n" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(4096)
            except socket.timeout:
                break
            if not chunk:
                out, self.buf = self.buf, b""
                raise ConnectionError(out)
            self.buf += chunk
        if b"\n" in self.buf:
            line, self.buf = self.buf.split(b"\n", 1)
            return line + b"\n"
        out, self.buf = self.buf, b""
        return out

    def close(self):
        self.sock.close()


class RawModbus:
    """Modbus TCP framing by hand, so that a garbled or missing reply is seen as it is."""

    def __init__(self, address, unit):
        self.sock = socket.create_connection(address, timeout=0.5)
        self.unit, self.tid = unit, 0

    def request(self, pdu, timeout=0.5):
        self.tid += 1
        self.sock.settimeout(timeout)
        self.sock.sendall(struct.pack(">HHHB", self.tid, 0, len(pdu) + 1, self.unit) + pdu)
        data = b""
        try:
            while len(data) < 7 or len(data) < 6 + struct.unpack(">H", data[4:6])[0]:
                chunk = self.sock.recv(512)
                if not chunk:
                    raise ConnectionError(data)
                data += chunk
                if len(data) >= 4 and data[2:4] != b"\x00\x00":
                    break  # not a Modbus reply: garbage
        except socket.timeout:
            pass
        return data

    def read(self, address, count):
        return self.request(struct.pack(">BHH", 3, address, count))

    def write(self, address, values):
        return self.request(struct.pack(">BHHB", 16, address, len(values), 2 * len(values))
                            + b"".join(struct.pack(">H", v) for v in values))

    def status(self):
        r = self.read(9, 2)
        assert len(r) == 13 and r[7] == 3, r
        return struct.unpack(">HH", r[9:13])

    def position(self):
        r = self.read(2, 2)
        return struct.unpack(">i", r[9:13])[0]

    def command(self, code):
        r = self.write(8, [code])
        assert len(r) == 12 and r[7] == 16, r

    def move(self, counts):
        hi, lo = struct.unpack(">HH", struct.pack(">i", counts))
        assert self.write(0, [hi, lo])[7] == 16
        self.command(1)

    def close(self):
        self.sock.close()


def ok_reply(r):
    return len(r) >= 9 and r[2:4] == b"\x00\x00" and r[7] < 0x80


class FaultsBase(unittest.TestCase):
    time_scale = 0
    faults = None

    def setUp(self):
        config = simharness.sim_bench_config()
        config["time_scale"] = self.time_scale
        self.sim = simharness.Sim(config, faults=self.faults)
        self.control = simharness.Control(self.sim)
        self.clients = []

    def tearDown(self):
        for c in self.clients:
            c.close()
        self.control.close()
        self.sim.__exit__(None, None, None)

    def add(self, **fault):
        r = self.control.call(op="add_fault", fault=fault)
        self.assertTrue(r["ok"], r)
        return r["id"]

    def fired(self, fault_id):
        for f in self.control.call(op="list_faults")["faults"]:
            if f["id"] == fault_id:
                return f["fired"]
        raise KeyError(fault_id)

    def meter(self, name="dmm-x"):
        self.clients.append(RawScpi(self.sim.tcp_address(name)))
        return self.clients[-1]

    def stage(self, name="sweep"):
        self.clients.append(RawModbus(self.sim.tcp_address(name), self.sim.unit(name)))
        return self.clients[-1]


class FromFaultsFile(FaultsBase):
    faults = [{"id": "quiet", "target": "dmm-x", "kind": "silence", "when": {"after_requests": 2}},
              {"id": "exc", "target": "sweep", "kind": "exception", "code": 6,
               "when": {"after_requests": 3}}]

    def test_meter_silence_after_two_requests_once(self):
        m = self.meter()
        self.assertEqual(m.ask("*IDN?"), IDN)
        self.assertEqual(m.ask("*IDN?"), IDN)
        self.assertEqual(m.ask("*IDN?"), b"")  # request 3: no answer
        self.assertEqual(m.ask("*IDN?"), IDN)  # count 1: only that one
        self.assertEqual(self.fired("quiet"), 1)
        other = self.meter("dmm-y")  # other meters are not affected
        for _ in range(4):
            self.assertEqual(other.ask("*IDN?"), IDN)

    def test_stage_exception_on_the_fourth_request_only(self):
        s = self.stage()
        for _ in range(3):
            self.assertTrue(ok_reply(s.read(0, 11)))
        r = s.read(0, 11)
        self.assertEqual((r[7], r[8]), (0x83, 6))  # exception 6, server busy
        self.assertTrue(ok_reply(s.read(0, 11)))
        self.assertEqual(self.fired("exc"), 1)


class MeterFaults(FaultsBase):
    def test_delay(self):
        fid = self.add(target="dmm-x", kind="delay", delay_s=0.6, when={"after_requests": 1})
        m = self.meter()
        t0 = time.monotonic()
        self.assertEqual(m.ask("*IDN?"), IDN)
        self.assertLess(time.monotonic() - t0, 0.3)
        t0 = time.monotonic()
        self.assertEqual(m.ask("*IDN?", timeout=2), IDN)
        self.assertGreaterEqual(time.monotonic() - t0, 0.6)
        t0 = time.monotonic()
        self.assertEqual(m.ask("*IDN?"), IDN)
        self.assertLess(time.monotonic() - t0, 0.3)
        self.assertEqual(self.fired(fid), 1)

    def test_garbage_and_truncated(self):
        g = self.add(target="dmm-y", kind="garbage", when={"after_requests": 1})
        m = self.meter("dmm-y")
        self.assertEqual(m.ask("*IDN?"), IDN)
        junk = m.ask("*IDN?")
        self.assertTrue(junk.endswith(b"\n") and junk != IDN and any(b >= 0x80 for b in junk))
        self.assertEqual(m.ask("*IDN?"), IDN)
        self.assertEqual(self.fired(g), 1)
        t = self.add(target="dmm-y", kind="truncate", when={"after_requests": 3})
        half = m.ask("*IDN?")
        self.assertTrue(IDN.startswith(half) and 0 < len(half) < len(IDN) - 1, half)
        self.assertEqual(self.fired(t), 1)

    def test_drop_connection(self):
        fid = self.add(target="dmm-z", kind="drop", when={"after_requests": 1})
        m = self.meter("dmm-z")
        self.assertEqual(m.ask("*IDN?"), IDN)
        with self.assertRaises(ConnectionError):
            m.ask("*IDN?")
        again = self.meter("dmm-z")  # reconnecting works, and the fault is spent
        self.assertEqual(again.ask("*IDN?"), IDN)
        self.assertEqual(self.fired(fid), 1)

    def test_overload_at_a_stage_position(self):
        fid = self.add(target="dmm-x", kind="overload", count=0,
                       when={"stage": "sweep", "at_deg": 90, "tolerance_deg": 0.5})
        m, s = self.meter(), self.stage()
        s.command(2)  # home (instant at time scale 0)
        self.assertNotEqual(m.ask("READ?"), b"+9.90000000E+37\n")
        s.move(90000)
        self.assertEqual(m.ask("READ?"), b"+9.90000000E+37\n")
        self.assertEqual(m.ask("READ?"), b"+9.90000000E+37\n")  # count 0: while there
        self.assertEqual(m.ask("SYST:ERR?"), b'+0,"No error"\n')
        s.move(120000)
        self.assertNotEqual(m.ask("READ?"), b"+9.90000000E+37\n")
        self.assertEqual(self.fired(fid), 3)  # the two READ? and the SYST:ERR? at 90 degrees

    def test_stops_answering_at_a_time(self):
        now = self.control.call(op="state")["time_s"]
        fid = self.add(target="dmm-x", kind="silence", count=0, when={"at_time_s": now + 1.0})
        m = self.meter()
        self.assertEqual(m.ask("*IDN?"), IDN)
        time.sleep(1.1)
        self.assertEqual(m.ask("*IDN?"), b"")
        self.assertEqual(m.ask("*IDN?"), b"")
        self.assertEqual(self.fired(fid), 2)

    def test_bad_fault_is_refused_with_a_reason(self):
        r = self.control.call(op="add_fault", fault={"target": "dmm-x", "kind": "stall"})
        self.assertFalse(r["ok"])
        self.assertIn("applies to stages", r["error"])
        r = self.control.call(op="add_fault", fault={"target": "nope", "kind": "drop"})
        self.assertIn("no stage or meter", r["error"])
        r = self.control.call(op="frobnicate")
        self.assertFalse(r["ok"])


class StageFaults(FaultsBase):
    time_scale = 0.02  # 90 degrees: about 3.5 s physical, 70 ms real

    def wait_done(self, s, timeout_s=2.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st, alarm = s.status()
            if st & 4 or alarm:
                return st, alarm
            time.sleep(0.02)
        return s.status()

    def test_stall_at_a_position_never_in_position(self):
        fid = self.add(target="sweep", kind="stall", when={"at_deg": 45})
        s = self.stage()
        s.command(2)
        self.wait_done(s)
        s.move(90000)
        time.sleep(0.5)  # far longer than the move takes
        st, alarm = s.status()
        self.assertEqual(s.position(), 45000)
        self.assertTrue(st & 2)  # still "moving"
        self.assertFalse(st & 4)  # never in position
        self.assertEqual(alarm, 0)
        s.command(3)  # stop clears it
        st, _ = self.wait_done(s)
        self.assertTrue(st & 4)
        s.move(0)  # the fault was one-shot
        st, _ = self.wait_done(s)
        self.assertTrue(st & 4)
        self.assertEqual(s.position(), 0)
        self.assertTrue(self.control.call(op="list_faults")["faults"][0]["armed_on_stage"])
        self.assertIsNotNone(fid)

    def test_alarm_after_requests(self):
        fid = self.add(target="index", kind="alarm", code=2, when={"after_requests": 3})
        s = self.stage("index")
        s.command(2)  # request 1
        self.assertEqual(s.status()[1], 0)  # request 2
        self.assertEqual(s.status()[1], 0)  # request 3
        st, alarm = s.status()  # request 4: the alarm comes now
        self.assertEqual(alarm, 2)
        self.assertTrue(st & 16)
        self.assertEqual(self.fired(fid), 1)
        s.command(4)  # reset
        self.assertEqual(s.status()[1], 0)

    def test_alarm_at_a_time_while_idle(self):
        now = self.control.call(op="state")["time_s"]
        self.add(target="sweep", kind="alarm", code=2, when={"at_time_s": now + 1.0})
        s = self.stage()
        self.assertEqual(s.status()[1], 0)
        time.sleep(1.1)
        self.assertEqual(s.status()[1], 2)

    def test_modbus_silence_delay_garbage_truncate_drop(self):
        s = self.stage()
        self.add(target="sweep", kind="silence", when={"after_requests": 1})
        self.assertTrue(ok_reply(s.read(0, 2)))
        self.assertEqual(s.read(0, 2), b"")
        self.assertTrue(ok_reply(s.read(0, 2)))
        self.add(target="sweep", kind="delay", delay_s=0.4, when={"after_requests": 3})
        t0 = time.monotonic()
        self.assertTrue(ok_reply(s.request(struct.pack(">BHH", 3, 0, 2), timeout=2)))
        self.assertGreaterEqual(time.monotonic() - t0, 0.4)
        self.add(target="sweep", kind="garbage", when={"after_requests": 4})
        r = s.read(0, 2)
        self.assertFalse(ok_reply(r))
        self.assertTrue(len(r) > 0)
        self.add(target="sweep", kind="truncate", when={"after_requests": 5})
        r = s.read(0, 2)
        self.assertTrue(0 < len(r) < 13, r)
        s = self.stage()  # a fresh link: the truncated reply left the old one out of step
        self.add(target="sweep", kind="drop", when={"after_requests": 7})
        self.assertTrue(ok_reply(s.read(0, 2)))
        with self.assertRaises(ConnectionError):
            s.read(0, 2)
        s = self.stage()
        self.assertTrue(ok_reply(s.read(0, 2)))
        self.assertTrue(all(f["fired"] == 1 for f in self.control.call(op="list_faults")["faults"]))


if __name__ == "__main__":
    unittest.main(verbosity=2)
