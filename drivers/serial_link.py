"""Host side of a serial line: open any pyserial URL (a pty path, /dev/ttyUSB0, socket://,
loop://) with the framing the instrument uses. The same host driver reads an emulator on a
pty and a real instrument on a USB adapter, unchanged."""

from __future__ import annotations

import serial

from drivers.device import bits_per_byte

_PARITY = {"N": serial.PARITY_NONE, "E": serial.PARITY_EVEN, "O": serial.PARITY_ODD}
_STOP = {"1": serial.STOPBITS_ONE, "2": serial.STOPBITS_TWO}


def open_serial(url: str, baud: int = 9600, framing: str = "8N1",
                timeout: float | None = 0.05, **kwargs: object) -> serial.SerialBase:
    """Open ``url`` at ``baud`` (bit/s) with ``framing`` ('8N1', '8N2', ...); ``timeout`` s
    for reads. Raises ValueError naming the bad argument, serial.SerialException if the
    port cannot be opened."""
    bits_per_byte(framing)  # validates
    if int(baud) <= 0:
        raise ValueError(f"baud must be > 0, got {baud}")
    return serial.serial_for_url(
        url, baudrate=int(baud), bytesize=int(framing[0]), parity=_PARITY[framing[1]],
        stopbits=_STOP[framing[2]], timeout=timeout, **kwargs)
