"""``vllsa_serial``: python-can's ``serial`` interface with buffered, syscall-light I/O.

Same wire format as :class:`can.interfaces.serial.SerialBus` (one frame is
``0xAA``, timestamp [ms] ``<I``, DLC ``B``, arbitration id ``<I`` with the
extended/RTR/error flags, DLC data bytes, ``0xBB``), so either end of a pty
pair may run the stock interface.  What differs:

* reception reads every byte the port holds in one ``os.read`` and cuts frames
  from a buffer, where the stock bus makes six ``read`` calls (each a
  ``select`` and a ``read``) per frame: on this machine a frame costs ≈ 46 µs
  through the stock bus (``docs/performance.md``);
* ``recv(timeout)`` honours its timeout (the stock bus uses the port's);
* ``send`` is one ``os.write`` of the assembled frame.

Registered as the python-can interface ``vllsa_serial`` (an entry point in
``pyproject.toml``): ``can.Bus(interface="vllsa_serial", channel="/tmp/A")``
or ``vllsa deploy --interface vllsa_serial --channel /tmp/A``.  A byte stream
that loses sync (a corrupt frame) is re-synchronised at the next ``0xAA``;
the skipped bytes are counted in :attr:`BufferedSerialBus.bytes_dropped` and
the bad frame raises :class:`can.CanOperationError` once (a loop counts it and
goes on).
"""

from __future__ import annotations

import os
import select
import struct
import time

import can
from can.interfaces.serial.serial_can import (CAN_EFF_FLAG, CAN_ERR_FLAG, CAN_ID_MASK_EXT, CAN_ID_MASK_STD,
                                              CAN_RTR_FLAG, SerialBus)

START, END = 0xAA, 0xBB
"""Frame delimiters of python-can's serial format."""
_HEADER = struct.Struct("<BIBI")  # start byte, timestamp [ms], DLC, arbitration id
_MAX_DLC = 8
_READ_CHUNK = 4096  # bytes per os.read [B]


class BufferedSerialBus(SerialBus):
    """python-can's serial bus with one ``os.read`` per poll and one ``os.write`` per frame.

    Args: as :class:`can.interfaces.serial.SerialBus` (``channel`` the port or
    pty, ``baudrate``, ``timeout`` the port's read timeout [s], unused here
    because :meth:`recv` takes its own, ``rtscts``).
    """

    def __init__(self, channel, *args, **kwargs):
        super().__init__(channel, *args, **kwargs)
        self._fd = self._ser.fileno()
        os.set_blocking(self._fd, False)
        self._buffer = bytearray()
        self.bytes_dropped = 0
        """Bytes skipped to re-synchronise on a frame start [B]."""

    # -- reception ------------------------------------------------------------------------------
    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self._next_frame()
        if msg is not None:
            return msg, False
        deadline = None if timeout is None else time.monotonic() + max(timeout, 0.0)
        while True:
            if self._fill():
                msg = self._next_frame()
                if msg is not None:
                    return msg, False
                continue  # a partial frame: wait for the rest
            wait = None if deadline is None else deadline - time.monotonic()
            if wait is not None and wait <= 0:
                return None, False
            ready, _, _ = select.select([self._fd], [], [], wait)
            if not ready:
                return None, False

    def _fill(self) -> bool:
        """Append what the port holds to the buffer; True if anything came."""
        try:
            chunk = os.read(self._fd, _READ_CHUNK)
        except BlockingIOError:
            return False
        except OSError as err:
            raise can.CanOperationError(f"could not read from serial port {self.channel_info}: {err}") from err
        if not chunk:
            return False
        self._buffer += chunk
        return True

    def _next_frame(self) -> can.Message | None:
        """Cut one frame off the buffer (None if it holds no complete frame)."""
        buf = self._buffer
        while buf:
            if buf[0] != START:
                start = buf.find(START)
                dropped = len(buf) if start < 0 else start
                del buf[:dropped]
                self.bytes_dropped += dropped
                continue
            if len(buf) < _HEADER.size:
                return None
            _, stamp, dlc, arbitration_id = _HEADER.unpack_from(buf)
            if dlc > _MAX_DLC:
                del buf[:1]
                self.bytes_dropped += 1
                raise can.CanOperationError(f"received DLC {dlc} exceeds {_MAX_DLC}; valid: 0-{_MAX_DLC}")
            end = _HEADER.size + dlc
            if len(buf) <= end:
                return None
            if buf[end] != END:
                bad = buf[end]
                del buf[:1]
                self.bytes_dropped += 1
                raise can.CanOperationError(f"invalid delimiter byte 0x{bad:02X} while reading a frame; "
                                            f"valid: 0x{END:02X}")
            data = bytes(buf[_HEADER.size:end])
            del buf[:end + 1]
            extended = bool(arbitration_id & CAN_EFF_FLAG)
            return can.Message(
                timestamp=stamp / 1000.0,
                arbitration_id=arbitration_id & (CAN_ID_MASK_EXT if extended else CAN_ID_MASK_STD),
                is_extended_id=extended, is_error_frame=bool(arbitration_id & CAN_ERR_FLAG),
                is_remote_frame=bool(arbitration_id & CAN_RTR_FLAG), dlc=dlc, data=data)
        return None

    # -- transmission ---------------------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Write ``msg`` in one ``os.write`` (waits up to ``timeout`` [s] for room, None: forever).

        Raises:
            ValueError: a timestamp that does not fit 32 bits of milliseconds.
            can.CanOperationError: the port is closed or stays full.
        """
        arbitration_id = msg.arbitration_id & (CAN_ID_MASK_EXT if msg.is_extended_id else CAN_ID_MASK_STD)
        arbitration_id |= (CAN_EFF_FLAG if msg.is_extended_id else 0) | (CAN_ERR_FLAG if msg.is_error_frame else 0)
        arbitration_id |= CAN_RTR_FLAG if msg.is_remote_frame else 0
        try:
            header = _HEADER.pack(START, int(msg.timestamp * 1000), msg.dlc, arbitration_id)
        except struct.error:
            raise ValueError(f"timestamp {msg.timestamp!r} s is out of range; valid: 0 to 4294967.295 s") from None
        frame = memoryview(header + bytes(msg.data) + bytes((END,)))
        deadline = None if timeout is None else time.monotonic() + timeout
        while frame:
            try:
                frame = frame[os.write(self._fd, frame):]
                continue
            except BlockingIOError:
                pass
            except OSError as err:
                raise can.CanOperationError(f"writing to serial port {self.channel_info} failed: {err}") from err
            wait = None if deadline is None else deadline - time.monotonic()
            if (wait is not None and wait <= 0) or not select.select([], [self._fd], [], wait)[1]:
                raise can.CanOperationError(f"serial port {self.channel_info} stayed full for {timeout} s")
