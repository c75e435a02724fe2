"""An independent Modbus TCP server (python3-pymodbus) with the I/O module's register map
(docs/modbus_register_map.md), for io_module_integration_test.cc.

Usage: pymodbus_io_server.py PORT APPROVAL DEADMAN ESTOP_CHAIN_CLOSED
Serves on 127.0.0.1:PORT; the alive counter (input register 0) increments every 10 ms.
Prints "ready" once listening. Runs until killed.
"""
import logging
import socket
import sys
import threading
import time

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server import StartTcpServer

DEVICE_ID = 0x10C7


def main() -> int:
    logging.getLogger("pymodbus").setLevel(logging.CRITICAL)  # connection probes log as errors
    port, approval, deadman, chain = (int(value) for value in sys.argv[1:5])
    # zero_mode: protocol address 0 is element 0 (no off-by-one).
    slave = ModbusSlaveContext(
        di=ModbusSequentialDataBlock(0, [approval, deadman, chain]),
        co=ModbusSequentialDataBlock(0, [0, 0, 0]),
        hr=ModbusSequentialDataBlock(0, [0] * 8),
        ir=ModbusSequentialDataBlock(0, [0, 0x0100, DEVICE_ID]),
        zero_mode=True)
    context = ModbusServerContext(slaves=slave, single=True)

    def tick():
        counter = 0
        while True:
            counter = (counter + 1) & 0xFFFF
            slave.setValues(4, 0, [counter])
            time.sleep(0.01)

    def announce():
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                print("ready", flush=True)
                return
            except OSError:
                time.sleep(0.05)

    threading.Thread(target=tick, daemon=True).start()
    threading.Thread(target=announce, daemon=True).start()
    StartTcpServer(context=context, address=("127.0.0.1", port))
    return 0


if __name__ == "__main__":
    sys.exit(main())
