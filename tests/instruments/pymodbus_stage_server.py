#!/usr/bin/python3
"""An independent peer for the stage driver: a rotary stage with calbench's `generic`
register map (issue 4), served by Debian's python3-pymodbus 3.0.0 on loopback TCP.

Holding registers, 0-based, 32-bit values two's complement high word first:
  0-1 target (i32), 2-3 position (i32, read only), 4-5 speed counts/s, 6-7 acceleration,
  8 command (1 move, 2 home, 3 stop, 4 reset alarm; reads 0 once taken),
  9 status (bit0 ready, bit1 moving, bit2 in position, bit3 homed, bit4 alarm, read only),
  10 alarm (0 none, 1 soft limit, 2 stall, 3 not homed, 4 bad command, read only).
Motion is linear at the commanded speed. Writes to read-only registers answer exception 2.

Usage: pymodbus_stage_server.py [--port 0] [--units 1,2]
Prints "PORT <n>" on stdout once listening; stops on SIGTERM.
"""
import argparse
import asyncio
import logging
import signal
import sys
import time

from pymodbus.datastore import ModbusServerContext, ModbusSlaveContext
from pymodbus.server.async_io import ModbusTcpServer

TARGET, POSITION, SPEED, ACCEL, COMMAND, STATUS, ALARM = 0, 2, 4, 6, 8, 9, 10
SIZE = 11
READ_ONLY = {2, 3, 9, 10}
WRITE_CODES = (6, 16, 23)


def words(value):
    value &= 0xFFFFFFFF
    return [value >> 16, value & 0xFFFF]


def from_words(high, low):
    value = (high << 16) | low
    return value - (1 << 32) if value & 0x80000000 else value


class StageContext(ModbusSlaveContext):
    """One stage: the generic map over a simple motion model."""

    def __init__(self):
        super().__init__(zero_mode=True)
        self.regs = [0] * SIZE
        self.pos = 0.0
        self.start = 0.0
        self.target = 0.0
        self.speed = 1.0
        self.t0 = 0.0
        self.moving = False
        self.homing = False
        self.homed = False
        self.alarm = 0
        self.publish()

    def update(self):
        if not self.moving:
            return
        distance = self.target - self.start
        duration = abs(distance) / self.speed
        frac = 1.0 if duration <= 0 else min(1.0, (time.monotonic() - self.t0) / duration)
        self.pos = self.start + distance * frac
        if frac >= 1.0:
            self.moving = False
            if self.homing:
                self.homing = False
                self.homed = True

    def publish(self):
        self.update()
        self.regs[POSITION:POSITION + 2] = words(round(self.pos))
        status = 0
        if self.alarm == 0:
            status |= 1 << 0
        if self.moving:
            status |= 1 << 1
        if not self.moving and self.alarm == 0:
            status |= 1 << 2
        if self.homed:
            status |= 1 << 3
        if self.alarm:
            status |= 1 << 4
        self.regs[STATUS] = status
        self.regs[ALARM] = self.alarm

    def start_motion(self, target, speed):
        self.update()
        self.start = self.pos
        self.target = float(target)
        self.speed = max(1.0, abs(float(speed)))
        self.t0 = time.monotonic()
        self.moving = True

    def command(self, code):
        if code == 1:
            if self.alarm:
                return
            if not self.homed:
                self.alarm = 3
                return
            self.homing = False
            self.start_motion(from_words(*self.regs[TARGET:TARGET + 2]),
                              from_words(*self.regs[SPEED:SPEED + 2]))
        elif code == 2:
            if self.alarm:
                return
            self.homing = True
            self.start_motion(0, max(1000, from_words(*self.regs[SPEED:SPEED + 2])))
        elif code == 3:
            self.update()
            self.moving = False
            self.homing = False
        elif code == 4:
            self.alarm = 0
        else:
            self.alarm = 4

    # pymodbus datastore interface
    def validate(self, fc_as_hex, address, count=1):
        if address < 0 or address + count > SIZE:
            return False
        if fc_as_hex in WRITE_CODES and any(a in READ_ONLY for a in range(address, address + count)):
            return False
        return True

    def getValues(self, fc_as_hex, address, count=1):
        self.publish()
        return self.regs[address:address + count]

    def setValues(self, fc_as_hex, address, values):
        self.regs[address:address + len(values)] = values
        if address <= COMMAND < address + len(values) and self.regs[COMMAND] != 0:
            code = self.regs[COMMAND]
            self.regs[COMMAND] = 0
            self.command(code)
        self.publish()


async def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=0)
    parser.add_argument("--units", default="1")
    args = parser.parse_args()
    logging.basicConfig(level=logging.CRITICAL)  # exceptions answered on purpose are not errors
    units = [int(u) for u in args.units.split(",")]
    context = ModbusServerContext(slaves={u: StageContext() for u in units}, single=False)
    server = ModbusTcpServer(context, address=("127.0.0.1", args.port), allow_reuse_address=True)
    task = asyncio.create_task(server.serve_forever())
    await server.serving
    port = server.server.sockets[0].getsockname()[1]
    print(f"PORT {port}", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    loop.add_signal_handler(signal.SIGTERM, stop.set)
    loop.add_signal_handler(signal.SIGINT, stop.set)
    await stop.wait()
    await server.shutdown()
    task.cancel()


if __name__ == "__main__":
    asyncio.run(main())
    sys.exit(0)
