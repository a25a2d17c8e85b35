"""
Plain CDR buffers read with bounds checks: what the raw message readers share.

:func:`payload_of` checks the 4-byte encapsulation header of a serialised
message (plain CDR, XCDR1, little or big endian: what
``rclpy.serialization.serialize_message`` and a raw subscription give) and
returns the payload after it as a :class:`CdrPayload`, whose reads raise
ValueError naming the message, the field and the bytes they need before
anything is read out of bounds. Offsets are payload offsets: CDR aligns
every primitive to its size relative to the payload (:func:`align`).
"""

import functools
import struct

#: Byte order (numpy/struct prefix) of each encapsulation kind the readers read.
BYTE_ORDERS = {0x0000: '>', 0x0001: '<'}
#: Names of the encapsulation kinds, for the message that refuses the others.
ENCAPSULATION_NAMES = {0x0000: 'CDR_BE', 0x0001: 'CDR_LE', 0x0002: 'PL_CDR_BE',
                       0x0003: 'PL_CDR_LE', 0x0006: 'CDR2_BE', 0x0007: 'CDR2_LE',
                       0x0008: 'D_CDR2_BE', 0x0009: 'D_CDR2_LE', 0x000a: 'PL_CDR2_BE',
                       0x000b: 'PL_CDR2_LE'}


@functools.lru_cache(maxsize=64)
def _struct(fmt: str) -> struct.Struct:
    """Return the compiled struct of format ``fmt``."""
    return struct.Struct(fmt)


def align(offset: int, size: int) -> int:
    """Return ``offset`` rounded up to a multiple of ``size`` (a power of two) [bytes]."""
    return (offset + size - 1) & -size


class CdrPayload:
    """The payload (after the encapsulation header) of a CDR buffer, read with bounds checks."""

    def __init__(self, data: memoryview, order: str, message: str) -> None:
        """Wrap ``data`` (the payload) in byte order ``order``; ``message`` names its type."""
        self.data = data
        self.size = len(data)
        self.order = order
        self.message = message

    def need(self, offset: int, size: int, what: str) -> None:
        """Raise ValueError unless payload bytes ``offset``..``offset + size`` exist."""
        if offset + size > self.size:
            raise ValueError(f'{self.message} CDR is truncated: {what} needs payload bytes '
                             f'{offset}..{offset + size}, the payload has {self.size}')

    def uints(self, offset: int, fmt: str, what: str) -> tuple:
        """Return the values of struct format ``fmt`` at ``offset``, checked."""
        layout = _struct(self.order + fmt)
        if offset + layout.size > self.size:
            self.need(offset, layout.size, what)
        return layout.unpack_from(self.data, offset)

    def name(self, offset: int, size: int, what: str) -> bytes:
        """Return the bytes (no NUL) of a CDR string of length ``size`` at ``offset``."""
        if size == 0:
            raise ValueError(f'{self.message} CDR: {what} has string length 0 (a CDR string '
                             'counts its NUL terminator)')
        self.need(offset, size, what)
        raw = bytes(self.data[offset:offset + size])
        if raw[-1] != 0:
            raise ValueError(f'{self.message} CDR: {what} is not NUL-terminated')
        return raw[:-1]


def payload_of(data, message: str) -> CdrPayload:
    """
    Return the payload of the serialised ``message`` (its type's name) in ``data``.

    ``data`` is bytes-like (TypeError otherwise). Raises ValueError for
    fewer than 4 bytes or an encapsulation other than plain CDR.
    """
    view = memoryview(data).cast('B')
    if len(view) < 4:
        raise ValueError(f'{message} CDR is truncated: {len(view)} bytes, shorter than the '
                         '4-byte encapsulation header')
    kind = view[0] << 8 | view[1]
    order = BYTE_ORDERS.get(kind)
    if order is None:
        name = ENCAPSULATION_NAMES.get(kind, 'unknown')
        raise ValueError(f'{message} CDR: encapsulation 0x{kind:04x} ({name}) is not plain '
                         'CDR (0x0001 CDR_LE or 0x0000 CDR_BE)')
    return CdrPayload(view[4:], order, message)
