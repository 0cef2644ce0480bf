"""Debian's pymodbus (3.0.0) drives the simulated stages: home, move, position, status."""
import os
import struct
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import simharness  # noqa: E402
from pymodbus.client import ModbusSerialClient, ModbusTcpClient  # noqa: E402

READY, MOVING, IN_POSITION, HOMED, ALARM = 1, 2, 4, 8, 16  # generic status bits


def i32(hi, lo):
    return struct.unpack(">i", struct.pack(">HH", hi, lo))[0]


def words(value):
    hi, lo = struct.unpack(">HH", struct.pack(">i", value))
    return [hi, lo]


class GenericStage:
    def __init__(self, client, unit):
        self.c, self.unit = client, unit

    def regs(self):
        r = self.c.read_holding_registers(0, 11, slave=self.unit)
        assert not r.isError(), r
        return r.registers

    def position(self):
        r = self.regs()
        return i32(r[2], r[3])

    def status(self):
        return self.regs()[9]

    def alarm(self):
        return self.regs()[10]

    def command(self, code):
        r = self.c.write_register(8, code, slave=self.unit)
        assert not r.isError(), r

    def move(self, counts):
        assert not self.c.write_registers(0, words(counts), slave=self.unit).isError()
        self.command(1)

    def wait_in_position(self, timeout_s=5):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            s = self.status()
            if s & IN_POSITION and not s & MOVING:
                return s
            time.sleep(0.02)
        raise AssertionError("not in position, status %d" % self.status())


class PymodbusTcpStage(unittest.TestCase):
    def setUp(self):
        config = simharness.sim_bench_config()
        config["time_scale"] = 0.2  # a 90 degree move (3.5 s physical) takes 0.7 s
        self.sim = simharness.Sim(config)
        host, port = self.sim.tcp_address("sweep")
        self.client = ModbusTcpClient(host, port=port, timeout=2)
        self.assertTrue(self.client.connect())
        self.sweep = GenericStage(self.client, self.sim.unit("sweep"))
        self.index = GenericStage(self.client, self.sim.unit("index"))

    def tearDown(self):
        self.client.close()
        self.assertEqual(self.sim.stop(), 0)
        self.sim.__exit__(None, None, None)

    def test_ready_file_has_bound_ports_and_units(self):
        self.assertNotIn(":0?", self.sim.endpoint("sweep"))
        self.assertEqual(self.sim.tcp_address("sweep"), self.sim.tcp_address("index"))
        self.assertEqual((self.sim.unit("sweep"), self.sim.unit("index")), (1, 2))

    def test_home_then_move_and_read_position_and_status(self):
        self.assertEqual(self.sweep.status() & HOMED, 0)
        self.sweep.command(2)  # home
        s = self.sweep.wait_in_position()
        self.assertTrue(s & HOMED and s & READY)
        self.assertEqual(self.sweep.position(), 0)
        self.sweep.move(90000)  # 90 degrees
        time.sleep(0.02)
        s = self.sweep.status()
        self.assertTrue(s & MOVING, s)
        self.assertFalse(s & IN_POSITION, s)
        mid = self.sweep.position()
        self.assertTrue(0 < mid < 90000, mid)
        self.sweep.wait_in_position()
        self.assertEqual(self.sweep.position(), 90000)
        self.assertEqual(self.sweep.alarm(), 0)
        # Negative targets travel as two's complement, high word first.
        self.sweep.move(-45500)
        self.sweep.wait_in_position()
        self.assertEqual(self.sweep.position(), -45500)
        # The index stage (unit 2) is independent of the sweep stage.
        self.assertEqual(self.index.status() & HOMED, 0)

    def test_move_while_not_homed_is_alarm_3_and_soft_limit_is_alarm_1(self):
        self.index.move(10000)
        s = self.index.status()
        self.assertTrue(s & ALARM)
        self.assertEqual(self.index.alarm(), 3)
        self.index.command(4)  # reset alarm
        self.assertEqual(self.index.alarm(), 0)
        self.index.command(2)
        self.index.wait_in_position()
        self.index.move(400000)  # beyond +370 degrees
        self.assertEqual(self.index.alarm(), 1)
        self.assertEqual(self.index.position(), 0)
        self.index.command(4)
        self.index.command(9)  # no such command
        self.assertEqual(self.index.alarm(), 4)

    def test_exceptions_for_read_only_and_bad_addresses(self):
        r = self.client.write_registers(2, [0, 1], slave=1)  # position is read only
        self.assertTrue(r.isError())
        self.assertEqual(r.exception_code, 2)
        r = self.client.write_register(9, 1, slave=1)  # status is read only
        self.assertEqual(r.exception_code, 2)
        r = self.client.read_holding_registers(5, 10, slave=1)  # beyond register 10
        self.assertEqual(r.exception_code, 2)
        r = self.client.read_holding_registers(0, 2, slave=7)  # no unit 7 on this link
        self.assertTrue(r.isError())
        self.assertFalse(self.client.read_holding_registers(0, 11, slave=1).isError())

    def test_many_clients_at_once(self):
        host, port = self.sim.tcp_address("sweep")
        others = [ModbusTcpClient(host, port=port, timeout=2) for _ in range(4)]
        for o in others:
            self.assertTrue(o.connect())
        self.sweep.command(2)
        self.sweep.wait_in_position()
        for o in others:
            r = o.read_holding_registers(9, 1, slave=1)
            self.assertTrue(r.registers[0] & HOMED)
            o.close()


class PymodbusRtuOrientalAz(unittest.TestCase):
    """The index stage with the oriental-az profile on Modbus RTU over a pseudo-terminal."""

    def setUp(self):
        config = simharness.sim_bench_config()
        config["time_scale"] = 0
        index = config["stages"][1]
        # 8N1: a pty rejects PARENB (even parity) with EINVAL on some kernels.
        index["endpoint"] = "modbus-rtu:///dev/ptmx?baud=19200&data=8&parity=none&stop=1&unit=3"
        index["profile"] = "oriental-az"
        index["counts_per_deg"] = 100
        # The sweep stage (generic, unit 1) shares the line: RS-485 multi-drop.
        config["stages"][0]["endpoint"] = index["endpoint"].replace("unit=3", "unit=1")
        self.sim = simharness.Sim(config)
        self.assertEqual(self.sim.device("sweep"), self.sim.device("index"))
        self.device = self.sim.device("index")
        self.assertTrue(self.device.startswith("/dev/pts/"), self.device)
        self.client = ModbusSerialClient(method="rtu", port=self.device, baudrate=19200,
                                         parity="N", stopbits=1, bytesize=8, timeout=1)
        self.assertTrue(self.client.connect())

    def tearDown(self):
        self.client.close()
        self.sim.__exit__(None, None, None)

    def read_i32(self, address):
        r = self.client.read_holding_registers(address, 2, slave=3)
        self.assertFalse(r.isError(), r)
        return i32(*r.registers)

    def status(self):
        r = self.client.read_holding_registers(0x7F, 1, slave=3)
        self.assertFalse(r.isError(), r)
        return r.registers[0]

    def test_home_and_direct_data_move(self):
        # ZHOME is bit 4 of the remote input register, pulsed.
        self.assertFalse(self.client.write_register(0x7D, 1 << 4, slave=3).isError())
        self.assertFalse(self.client.write_register(0x7D, 0, slave=3).isError())
        self.assertTrue(self.status() & (1 << 14))  # IN-POS
        # Direct data operation: one FC16 write of the whole block, trigger = 1 starts it.
        block = (words(0) + words(1) + words(12345) + words(3000) + words(6000) + words(6000)
                 + words(1000) + words(1))
        self.assertFalse(self.client.write_registers(0x58, block, slave=3).isError())
        self.assertEqual(self.read_i32(0xCC), 12345)
        s = self.status()
        self.assertTrue(s & (1 << 14) and s & (1 << 5))  # IN-POS, READY
        self.assertEqual(self.read_i32(0x80), 0)
        r = self.client.write_registers(0xCC, [0, 0], slave=3)  # feedback position: read only
        self.assertEqual(r.exception_code, 2)

    def test_two_units_on_one_line(self):
        self.assertFalse(self.client.write_register(8, 2, slave=1).isError())  # home the sweep
        r = self.client.read_holding_registers(0, 11, slave=1)
        self.assertFalse(r.isError(), r)
        self.assertEqual(r.registers[9] & (HOMED | IN_POSITION), HOMED | IN_POSITION)
        self.assertTrue(self.status() & (1 << 5))  # unit 3 answers on the same line
        self.assertEqual(self.sim.log_text().count("CRC error"), 0)


if __name__ == "__main__":
    unittest.main(verbosity=2)
