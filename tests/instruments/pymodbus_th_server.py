#!/usr/bin/python3
"""An independent peer for the environment sensor's built-in register maps, served by Debian's
python3-pymodbus 3.0.0 on loopback TCP. Each unit answers both maps:

  xy-md02 (the XY-MD02 manual's frames):     input registers 0x0001 temperature (signed,
      0.1 degC), 0x0002 humidity (0.1 %RH); the manual's example values 0xFF33 (-20.5 degC)
      and 0x0222 (54.6 %RH).
  novus-rht-485 (the Novus RHT manual's table): holding registers 7 temperature, 8 humidity
      (signed, tenths), 16 the error value (-9999); 253 (25.3 degC) and 456 (45.6 %RH).

The second unit of --units has a failed sensor element: its measurement registers hold the
Novus error value -9999 (0xD8F1). Any other address answers exception 2, any write too.

Usage: pymodbus_th_server.py [--port 0] [--units 1,2]
Prints "PORT <n>" on stdout once listening; stops on SIGTERM.
"""
from pymodbus.datastore import ModbusSlaveContext

from pymodbus_peer import main

READ_HOLDING, READ_INPUT = 3, 4
ERROR_VALUE = -9999 & 0xFFFF
made = []


class TransmitterContext(ModbusSlaveContext):
    """One transmitter: fixed readings, the failed one reporting its error value."""

    def __init__(self, failed):
        super().__init__(zero_mode=True)
        if failed:
            self.input = {1: ERROR_VALUE, 2: ERROR_VALUE}
            self.holding = {7: ERROR_VALUE, 8: ERROR_VALUE, 16: ERROR_VALUE}
        else:
            self.input = {1: 0xFF33, 2: 0x0222}
            self.holding = {7: 253, 8: 456, 16: ERROR_VALUE}

    def table(self, fc_as_hex):
        return {READ_INPUT: self.input, READ_HOLDING: self.holding}.get(fc_as_hex)

    def validate(self, fc_as_hex, address, count=1):
        table = self.table(fc_as_hex)
        return table is not None and all(a in table for a in range(address, address + count))

    def getValues(self, fc_as_hex, address, count=1):
        table = self.table(fc_as_hex)
        return [table[a] for a in range(address, address + count)]

    def setValues(self, fc_as_hex, address, values):
        raise AssertionError("validate() refuses every write")


def make_unit():
    made.append(TransmitterContext(failed=len(made) == 1))
    return made[-1]


if __name__ == "__main__":
    main(make_unit, __doc__.splitlines()[0])
