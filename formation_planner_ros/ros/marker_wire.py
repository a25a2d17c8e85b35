"""
``visualization_msgs/msg/MarkerArray`` read from its CDR bytes: what a threat is made of.

rclpy turns each Marker it receives into some fifteen Python message
objects (header, pose, scale, colour, lifetime, texture, mesh file, ...),
about 80 us a marker here: 0.7 ms for the nine markers of the paper's
scenario 1, in the replanner's executor thread, between a threat event and
its replan. The replanner subscribes raw and reads with
:func:`decode_marker_array` only what a threat is made of
(:class:`WireMarker`: header, ns, id, type, action, position, scale), and
steps over the rest of each marker with bounds checks.

Layout (plain CDR as in :mod:`.path_wire`: primitives aligned to their size
relative to the payload, strings counting their NUL): the marker count,
then per Marker: header (``sec``, ``nanosec``, frame_id), ns, id, type,
action (int32), pose (7 float64), scale (3 float64), color (4 float32),
lifetime (int32, uint32), frame_locked (bool), points (a sequence of 3
float64), colors (of 4 float32), texture_resource (string), texture
(``sensor_msgs/CompressedImage``: header, format, uint8[] data),
uv_coordinates (a sequence of 2 float32), text and mesh_resource
(strings), mesh_file (filename, uint8[] data), mesh_use_embedded_materials
(bool).

The strings it keeps read as rclpy reads them (cut at a NUL byte, invalid
UTF-8 replaced by U+FFFD), and so do the numbers, so that the threat set
:func:`~formation_planner_ros.ros.threat_markers.apply_marker_array` makes
of them is the one it makes of ``deserialize_message``'s objects (tested on
random and corrupted arrays). Refused with ValueError, before anything is
read out of bounds: truncated or garbage bytes, a string of length 0 or
without its terminator, and bytes after the last marker beyond the padding
to a multiple of 4 that Fast DDS adds between processes (a MarkerArray ends
on a bool: ``serialize_message`` gives 237 bytes for one marker, a raw
subscription in another process 240). The two bools are stepped over, any
byte: rclpy reads every byte other than 0 as True.
"""

import functools
import struct
from typing import NamedTuple, Tuple

from formation_planner_ros.ros.cdr import align, CdrPayload, payload_of

#: Smallest CDR size of a Marker [bytes]: empty strings and sequences, padding not counted
#: (header 8 + 5, ns 5, id/type/action 12, pose and scale 80, colour, lifetime and
#: frame_locked 25, points and colors 4 each, texture_resource 5, texture 8 + 5 + 5 + 4,
#: uv_coordinates 4, text 5, mesh_resource 5, mesh_file 5 + 4, the last bool 1).
MIN_MARKER_BYTES = 13 + 5 + 12 + 80 + 25 + 4 + 4 + 5 + 22 + 4 + 5 + 5 + 9 + 1


class WireStamp(NamedTuple):
    """A ``builtin_interfaces/Time``: ``sec`` [s] and ``nanosec`` [ns], as received."""

    sec: int
    nanosec: int


class WireHeader(NamedTuple):
    """A marker's ``std_msgs/Header``."""

    stamp: WireStamp
    frame_id: str


class WireVector(NamedTuple):
    """A point or vector: ``x``, ``y``, ``z`` [m]."""

    x: float
    y: float
    z: float


class WirePose(NamedTuple):
    """A marker's pose: its position (the orientation is not kept)."""

    position: WireVector


class WireMarker(NamedTuple):
    """The fields of a ``visualization_msgs/Marker`` that make a threat, same names."""

    header: WireHeader
    ns: str
    id: int  # noqa: A003 - the name of the Marker field
    type: int  # noqa: A003 - the name of the Marker field
    action: int
    pose: WirePose
    scale: WireVector


class WireMarkerArray(NamedTuple):
    """A ``visualization_msgs/MarkerArray``: its markers."""

    markers: Tuple[WireMarker, ...]


class _Layout(NamedTuple):
    """The compiled structs of one byte order."""

    u32: struct.Struct
    stamp: struct.Struct             # sec, nanosec
    stamp_size: struct.Struct        # sec, nanosec, the frame id's length
    ints: struct.Struct              # id, type, action
    doubles: struct.Struct           # pose (7), scale (3)
    tail: struct.Struct              # color (4 float32), lifetime, frame_locked
    before_text: struct.Struct       # colour to uv_coordinates, all empty (_BEFORE_TEXT)
    after_text: struct.Struct        # mesh_resource to the end, all empty (_AFTER_TEXT)


#: Most markers have no points, colours, texture or mesh (``text`` may be set): from
#: the colour to the uv_coordinates' count (colour, lifetime, frame_locked, the points'
#: and colors' counts, texture_resource (length 1, NUL), the texture's stamp, frame id
#: and format, its data's and the uv_coordinates' counts), and from mesh_resource to the
#: end (mesh_resource, mesh_file's filename and data, mesh_use_embedded_materials), they
#: then have one layout each: the pose ends on a multiple of 8, the text on any byte.
_BEFORE_TEXT = '4fiI' + 'B3x' + 'II' + 'IB3x' + 'iI' + 'IB3x' * 2 + 'II'
_AFTER_TEXT = 'IB3x' + 'IB3x' + 'IB'
#: The values they then hold: after frame_locked, the points' and colors' counts and
#: texture_resource (length 1, NUL); after the texture's stamp, its frame id and format
#: (length 1, NUL each) and the data's and uv_coordinates' counts; after the text,
#: mesh_resource and the mesh file's filename (length 1, NUL each) and its data's count.
_EMPTY_COUNTS = (0, 0, 1, 0)
_EMPTY_TEXTURE = (1, 0, 1, 0, 0, 0)
_EMPTY_MESH = (1, 0, 1, 0, 0)


@functools.lru_cache(maxsize=2)
def _layout(order: str) -> _Layout:
    """Return the structs of byte order ``order`` (``'<'`` or ``'>'``)."""
    return _Layout(struct.Struct(order + 'I'), struct.Struct(order + 'iI'),
                   struct.Struct(order + 'iII'),
                   struct.Struct(order + 'iii'), struct.Struct(order + '10d'),
                   struct.Struct(order + '4fiIB'), struct.Struct(order + _BEFORE_TEXT),
                   struct.Struct(order + _AFTER_TEXT))


def _rclpy_text(raw: bytes) -> str:
    """Return a string's bytes as rclpy reads them: up to a NUL, invalid UTF-8 replaced."""
    return raw.split(b'\x00', 1)[0].decode('utf-8', 'replace')


class _Reader:
    """A cursor over the payload of a MarkerArray; ``field`` names start ``markers[i].``."""

    def __init__(self, payload: CdrPayload) -> None:
        """Start at the payload's first byte."""
        self.payload = payload
        self.data = payload.data
        self.size = payload.size
        self.layout = _layout(payload.order)
        self.offset = 0
        self.index = -1                  # the marker being read (-1: the count)

    def _what(self, field: str) -> str:
        """Return the name of ``field`` of the marker being read, for a message."""
        return field if self.index < 0 else f'markers[{self.index}].{field}'

    def _need(self, offset: int, size: int, field: str) -> None:
        """Raise ValueError unless payload bytes ``offset``..``offset + size`` exist."""
        if offset + size > self.size:
            self.payload.need(offset, size, self._what(field))

    def unpack(self, layout: struct.Struct, alignment: int, field: str) -> tuple:
        """Return ``layout``'s values at the next multiple of ``alignment``, and step over them."""
        offset = (self.offset + alignment - 1) & -alignment
        self._need(offset, layout.size, field)
        self.offset = offset + layout.size
        return layout.unpack_from(self.data, offset)

    def string_bytes(self, size: int, field: str) -> bytes:
        """Return the bytes (no NUL) of the string of length ``size`` here, and step over it."""
        offset = self.offset
        if size == 0 or offset + size > self.size or self.data[offset + size - 1] != 0:
            self.payload.name(offset, size, self._what(field))       # says what is wrong
        self.offset = offset + size
        return bytes(self.data[offset:offset + size - 1])

    def string(self, field: str) -> bytes:
        """Return the bytes (no NUL) of the string at the next multiple of 4."""
        (size,) = self.unpack(self.layout.u32, 4, field)
        return self.string_bytes(size, field)

    def sequence(self, item_size: int, alignment: int, field: str) -> None:
        """Step over a sequence of ``item_size``-byte items aligned to ``alignment``."""
        (count,) = self.unpack(self.layout.u32, 4, field)
        if count:
            offset = align(self.offset, alignment)
            self._need(offset, count * item_size, field)
            self.offset = offset + count * item_size

    def _before_text(self) -> None:
        """Step from a marker's colour to its text (one read when all between is empty)."""
        layout = self.layout
        offset = self.offset            # a multiple of 8: after the pose
        if offset + layout.before_text.size <= self.size:
            v = layout.before_text.unpack_from(self.data, offset)[6:]    # from frame_locked
            if v[1:5] == _EMPTY_COUNTS and v[7:] == _EMPTY_TEXTURE:
                self.offset = offset + layout.before_text.size
                return
        self.unpack(layout.tail, 4, 'color')       # to frame_locked, any byte
        self.sequence(24, 8, 'points')
        self.sequence(16, 4, 'colors')
        self.string('texture_resource')
        self.unpack(layout.stamp, 4, 'texture.header.stamp')
        self.string('texture.header.frame_id')
        self.string('texture.format')
        self.sequence(1, 1, 'texture.data')
        self.sequence(8, 4, 'uv_coordinates')

    def _after_text(self) -> None:
        """Step from a marker's mesh_resource to its end (one read when all is empty)."""
        layout = self.layout
        offset = align(self.offset, 4)
        if offset + layout.after_text.size <= self.size:
            v = layout.after_text.unpack_from(self.data, offset)
            if v[:5] == _EMPTY_MESH:
                self.offset = offset + layout.after_text.size
                return
        self.string('mesh_resource')
        self.string('mesh_file.filename')
        self.sequence(1, 1, 'mesh_file.data')
        self._need(self.offset, 1, 'mesh_use_embedded_materials')     # any byte
        self.offset += 1

    def marker(self, i: int) -> WireMarker:
        """Return marker ``i``, which starts here, and step over it."""
        layout = self.layout
        self.index = i
        sec, nanosec, size = self.unpack(layout.stamp_size, 4, 'header')
        frame_id = _rclpy_text(self.string_bytes(size, 'header.frame_id'))
        ns = _rclpy_text(self.string('ns'))
        marker_id, kind, action = self.unpack(layout.ints, 4, 'id')
        doubles = self.unpack(layout.doubles, 8, 'pose')
        self._before_text()
        self.string('text')
        self._after_text()
        return WireMarker(WireHeader(WireStamp(sec, nanosec), frame_id), ns, marker_id, kind,
                          action, WirePose(WireVector(*doubles[:3])),
                          WireVector(*doubles[7:10]))


def decode_marker_array(data) -> WireMarkerArray:
    """
    Return the threat fields of every marker of a MarkerArray's CDR bytes.

    ``data`` is bytes-like (a raw subscription's message). Raises ValueError,
    saying what is wrong, for bytes that are not a complete MarkerArray (see
    the module docstring); TypeError for an object that is not bytes-like.
    """
    payload = payload_of(data, 'MarkerArray')
    reader = _Reader(payload)
    (count,) = reader.unpack(reader.layout.u32, 4, 'markers count')
    if count * MIN_MARKER_BYTES > payload.size - 4:
        raise ValueError(f'MarkerArray CDR: {count} markers need at least '
                         f'{count * MIN_MARKER_BYTES} bytes, only {payload.size - 4} follow '
                         'the count')
    markers = tuple(reader.marker(i) for i in range(count))
    # between processes Fast DDS pads the payload to a multiple of 4 bytes (the options of
    # the encapsulation header left 0): up to there the bytes are padding
    if not reader.offset <= payload.size <= align(reader.offset, 4):
        raise ValueError(f'MarkerArray CDR: {payload.size - reader.offset} bytes after the '
                         'last marker')
    return WireMarkerArray(markers)
