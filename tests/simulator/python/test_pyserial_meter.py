"""Debian's pyserial queries the simulated 34401A over SCPI TCP and over a pseudo-terminal."""
import os
import re
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import simharness  # noqa: E402
import serial  # noqa: E402

READING = re.compile(rb"^[+-]\d\.\d{8}E[+-]\d{2}$")


class Scpi:
    def __init__(self, port, eol):
        self.port, self.eol = port, eol

    def send(self, command):
        self.port.write(command.encode() + b"\n")

    def ask(self, command):
        self.send(command)
        line = self.port.readline()
        if not line:
            return None  # timeout: no reply
        assert line.endswith(self.eol), line
        return line[: -len(self.eol)]


class MeterOverTcp(unittest.TestCase):
    def setUp(self):
        config = simharness.sim_bench_config()
        config["time_scale"] = 0.01
        self.sim = simharness.Sim(config)
        host, port = self.sim.tcp_address("dmm-z")
        self.port = serial.serial_for_url("socket://%s:%d" % (host, port), timeout=2)
        self.scpi = Scpi(self.port, b"\n")

    def tearDown(self):
        self.port.close()
        self.sim.__exit__(None, None, None)

    def test_idn_configure_read_and_error_queue(self):
        self.assertEqual(self.scpi.ask("*IDN?"), b"HEWLETT-PACKARD,34401A,0,11-5-2")
        self.scpi.send("*RST;*CLS")
        self.scpi.send("CONF:VOLT:DC 10,3e-5")
        self.scpi.send("VOLT:DC:NPLC 1;:ZERO:AUTO OFF;:SAMP:COUN 10")
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'+0,"No error"')
        self.assertEqual(self.scpi.ask("VOLT:NPLC?;:SAMP:COUN?"), b"+1.00000000E+00;+10")
        reply = self.scpi.ask("READ?")
        values = reply.split(b",")
        self.assertEqual(len(values), 10)
        for v in values:
            self.assertRegex(v, READING)
        # The stage sits at 0/0: the z axis points up, u_z = 8.65 + 1.66 (1 + K2) V, within noise.
        mean = sum(float(v) for v in values) / len(values)
        self.assertAlmostEqual(mean, 8.65 + 1.66 * 1.001, delta=0.005)
        self.scpi.send("VOLT:BOGUS 1")
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'-113,"Undefined header"')
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'+0,"No error"')

    def test_init_fetch_and_overload(self):
        self.scpi.send("CONF:VOLT:DC 1")  # 1 V range: 10.3 V is far above it
        self.assertEqual(self.scpi.ask("READ?"), b"+9.90000000E+37")
        self.scpi.send("CONF:VOLT:DC 10;:SAMP:COUN 3;:INIT")
        self.assertEqual(len(self.scpi.ask("FETC?").split(b",")), 3)
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'+0,"No error"')


class MeterOverPty(unittest.TestCase):
    def setUp(self):
        config = simharness.sim_bench_config()
        config["time_scale"] = 0
        config["meters"][0]["endpoint"] = "serial:///dev/ptmx?baud=9600&data=8&parity=none&stop=2&flow=none"
        self.sim = simharness.Sim(config)
        device = self.sim.device("dmm-x")
        self.assertTrue(device.startswith("/dev/pts/"), device)
        self.port = serial.Serial(device, baudrate=9600, bytesize=8, parity="N", stopbits=2,
                                  timeout=0.5)
        self.scpi = Scpi(self.port, b"\r\n")

    def tearDown(self):
        self.port.close()
        self.sim.__exit__(None, None, None)

    def test_remote_required_crlf_replies_and_read(self):
        self.assertEqual(self.scpi.ask("*IDN?"), b"HEWLETT-PACKARD,34401A,0,11-5-2")
        self.assertIsNone(self.scpi.ask("READ?"))  # local: error 550 and no reply
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'+550,"Command not allowed in local"')
        self.scpi.send("SYST:REM")
        self.scpi.send("CONF:VOLT:DC 10,1e-4;:SAMP:COUN 4")
        values = self.scpi.ask("READ?").split(b",")
        self.assertEqual(len(values), 4)
        mean = sum(float(v) for v in values) / 4
        # x is horizontal at 0/0: u_x is the offset plus the small misalignment term.
        self.assertAlmostEqual(mean, 8.58, delta=0.01)
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'+0,"No error"')
        self.scpi.send("SYST:LOC")

    def test_device_clear_with_ctrl_c(self):
        self.scpi.send("SYST:REM")
        self.port.write(b"*IDN")  # half a command ...
        self.port.write(b"\x03")  # ... thrown away by the device clear
        time.sleep(0.02)
        self.assertEqual(self.scpi.ask("SYST:ERR?"), b'+0,"No error"')


class MeterOverPyvisaPy(unittest.TestCase):
    """The same through Debian's pyvisa-py: a raw TCP socket and an ASRL pseudo-terminal."""

    def setUp(self):
        import pyvisa
        config = simharness.sim_bench_config()
        config["time_scale"] = 0
        config["meters"][1]["endpoint"] = "serial:///dev/ptmx?baud=9600&data=8&parity=none&stop=2&flow=none"
        self.sim = simharness.Sim(config)
        self.rm = pyvisa.ResourceManager("@py")

    def tearDown(self):
        self.rm.close()
        self.sim.__exit__(None, None, None)

    def test_tcp_socket(self):
        host, port = self.sim.tcp_address("dmm-x")
        inst = self.rm.open_resource("TCPIP::%s::%d::SOCKET" % (host, port), read_termination="\n",
                                     write_termination="\n", timeout=2000)
        self.assertEqual(inst.query("*IDN?"), "HEWLETT-PACKARD,34401A,0,11-5-2")
        inst.write("CONF:VOLT:DC 10,1e-5")
        self.assertRegex(inst.query("READ?"), r"^[+-]\d\.\d{8}E[+-]\d{2}$")
        self.assertEqual(inst.query("SYST:ERR?"), '+0,"No error"')
        inst.close()

    def test_asrl_pty(self):
        from pyvisa import constants
        inst = self.rm.open_resource("ASRL%s::INSTR" % self.sim.device("dmm-y"), baud_rate=9600,
                                     data_bits=8, stop_bits=constants.StopBits.two,
                                     parity=constants.Parity.none, read_termination="\r\n",
                                     write_termination="\n", timeout=2000)
        inst.write("SYST:REM")
        inst.write("CONF:VOLT:DC 10,1e-4;:SAMP:COUN 2")
        self.assertEqual(len(inst.query("READ?").split(",")), 2)
        self.assertEqual(inst.query("SYST:ERR?"), '+0,"No error"')
        inst.close()


if __name__ == "__main__":
    unittest.main(verbosity=2)
