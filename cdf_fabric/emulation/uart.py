"""What a UART receives when the two ends of a serial line run at different rates.

A PTY carries bytes, not bits, so without help a client opened at the wrong
baud rate would talk to an emulated device perfectly.  `client_baud` reads the
rate the client set on the PTY's slave side, and `reframe` turns bytes sent at
one rate into what an 8N1 receiver sampling at another rate decodes: it
rebuilds the line level bit by bit (start bit low, 8 data bits LSB first,
stop bit high, idle high), waits for each falling edge, samples the middle of
each bit period at its own rate, and delivers a byte per frame.  A frame whose
stop bit is sampled low is a framing error, which Linux delivers as a 0x00
byte when IGNPAR and PARMRK are off (pyserial's and `tty.setraw`'s setting).
Rates within the usual UART tolerance (about 2 %) decode cleanly.
"""

from __future__ import annotations

import array
import fcntl
import struct
import termios

TCGETS2 = 0x802C542A            # _IOR('T', 0x2A, struct termios2) on x86-64 / arm64
_TERMIOS2_SPEEDS = 36           # offset of c_ispeed, c_ospeed in struct termios2
_BAUD_CONSTANTS = {getattr(termios, name): int(name[1:]) for name in dir(termios)
                   if name.startswith("B") and name[1:].isdigit()}


def client_baud(fd: int) -> int | None:
    """The output rate the client set on the terminal `fd` (the PTY slave), None if unknown."""
    buf = array.array("B", bytes(64))
    try:
        fcntl.ioctl(fd, TCGETS2, buf, True)
        speed = struct.unpack_from("I", buf, _TERMIOS2_SPEEDS + 4)[0]
        if speed:
            return int(speed)
    except OSError:
        pass
    try:
        return _BAUD_CONSTANTS.get(termios.tcgetattr(fd)[5])
    except (termios.error, OSError):
        return None


def _line_bits(data: bytes) -> list[int]:
    bits: list[int] = []
    for byte in data:
        bits.append(0)
        bits.extend((byte >> k) & 1 for k in range(8))
        bits.append(1)
    return bits


def reframe(data: bytes, tx_baud: int, rx_baud: int) -> bytes:
    """The bytes an 8N1 receiver at rx_baud decodes from `data` sent back to back at tx_baud."""
    if tx_baud == rx_baud or not data:
        return data
    bits = _line_bits(data)
    tx_bit, rx_bit = 1.0 / tx_baud, 1.0 / rx_baud
    end = len(bits) * tx_bit

    def level(t: float) -> int:
        i = int(t / tx_bit)
        return bits[i] if 0 <= i < len(bits) else 1

    out = bytearray()
    i = 0                       # index of the tx bit period where the search for a falling edge resumes
    while True:
        while i < len(bits) and not (bits[i] == 0 and (i == 0 or bits[i - 1] == 1)):
            i += 1
        if i >= len(bits):
            return bytes(out)
        edge = i * tx_bit
        if level(edge + 0.5 * rx_bit) != 0:      # a glitch shorter than half a bit: no start
            i += 1
            continue
        value = 0
        for k in range(8):
            value |= level(edge + (1.5 + k) * rx_bit) << k
        stop_t = edge + 9.5 * rx_bit
        out.append(value if level(stop_t) == 1 else 0x00)
        if stop_t >= end:
            return bytes(out)
        i = int(stop_t / tx_bit) + 1           # the receiver re-arms after the stop sample
