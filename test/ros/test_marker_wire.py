"""Tests of the MarkerArray reader: rclpy's bytes, every field stepped over, threats alike."""

import math
import struct
from typing import List, Optional

from formation_planner_ros.core.model import DETECTION, STRIKE
from formation_planner_ros.ros.marker_wire import decode_marker_array, WireMarkerArray
from formation_planner_ros.ros.threat_markers import apply_marker_array, threats_to_marker_array
from geometry_msgs.msg import Point
from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray, UVCoordinate

SETTINGS = settings(max_examples=120, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])

texts = st.one_of(st.sampled_from(['', 'map', 'odom', STRIKE, DETECTION, 'strik', 'wörld',
                                   '地图', 'x' * 13]),
                  st.text(st.characters(blacklist_categories=('Cs',),
                                        blacklist_characters='\x00'), max_size=9))
doubles = st.one_of(st.sampled_from([0.0, -0.0, 1e300, -1e-300, math.inf, -math.inf,
                                     math.nan, 80.0, 1500.0]),
                    st.floats(allow_nan=True, allow_infinity=True))
int32 = st.one_of(st.sampled_from([0, 1, 2, 3, -1, 2 ** 31 - 1, -2 ** 31]),
                  st.integers(-2 ** 31, 2 ** 31 - 1))


@st.composite
def markers(draw, bare: Optional[bool] = None) -> Marker:
    """Return a Marker with any values; ``bare`` (no points, texture, mesh...) or not."""
    m = Marker()
    m.header.frame_id = draw(texts)
    m.header.stamp.sec = draw(int32)
    m.header.stamp.nanosec = draw(st.integers(0, 2 ** 32 - 1))
    m.ns = draw(texts)
    m.id, m.type, m.action = draw(int32), draw(int32), draw(int32)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (draw(doubles) for _ in range(3))
    m.pose.orientation.w = draw(doubles)
    m.scale.x, m.scale.y, m.scale.z = (draw(doubles) for _ in range(3))
    m.color.r = 0.5
    m.lifetime.sec = draw(int32)
    m.frame_locked = draw(st.booleans())
    m.text = draw(texts)
    m.mesh_use_embedded_materials = draw(st.booleans())
    if bare if bare is not None else draw(st.booleans()):
        return m
    m.points = [Point(x=float(k), y=-1.0, z=2.5) for k in range(draw(st.integers(0, 3)))]
    m.colors = [ColorRGBA(r=0.25, a=1.0)] * draw(st.integers(0, 2))
    m.texture_resource = draw(texts)
    m.texture.header.frame_id = draw(texts)
    m.texture.format = draw(texts)
    m.texture.data = bytes(draw(st.integers(0, 7)))
    m.uv_coordinates = [UVCoordinate(u=0.5, v=0.25)] * draw(st.integers(0, 3))
    m.mesh_resource = draw(texts)
    m.mesh_file.filename = draw(texts)
    m.mesh_file.data = b'\x01' * draw(st.integers(0, 5))
    return m


def _bits(value: float) -> bytes:
    return struct.pack('<d', value)


def assert_same_markers(got: WireMarkerArray, msg: MarkerArray) -> None:
    """Assert the reader's markers carry rclpy's values (floats bit for bit)."""
    assert len(got.markers) == len(msg.markers)
    for wire, marker in zip(got.markers, msg.markers):
        assert (wire.header.frame_id, wire.header.stamp.sec, wire.header.stamp.nanosec,
                wire.ns, wire.id, wire.type, wire.action) == (
            marker.header.frame_id, marker.header.stamp.sec, marker.header.stamp.nanosec,
            marker.ns, marker.id, marker.type, marker.action)
        p, s = marker.pose.position, marker.scale
        assert [_bits(v) for v in wire.pose.position + wire.scale] == [
            _bits(v) for v in (p.x, p.y, p.z, s.x, s.y, s.z)]


@SETTINGS
@given(st.lists(markers(), max_size=6))
def test_reads_what_rclpy_reads(batch):
    """Random markers, bare (the one-read path) and full (field by field)."""
    msg = MarkerArray(markers=batch)
    data = serialize_message(msg)
    reference = deserialize_message(data, MarkerArray)
    for view in (data, bytearray(data), memoryview(data)):
        assert_same_markers(decode_marker_array(view), reference)


def test_the_threat_publishers_markers_and_an_empty_array():
    """The package's own threat markers (a text each), and no marker at all."""
    from formation_planner_ros.evaluation.scenarios import paper_scenario
    msg = threats_to_marker_array(paper_scenario(1).threats, 'map')
    assert_same_markers(decode_marker_array(serialize_message(msg)), msg)
    assert decode_marker_array(serialize_message(MarkerArray())).markers == ()


def _samples() -> List[bytes]:
    bare = Marker(ns=STRIKE, id=3, type=Marker.CYLINDER, text='t3')
    bare.header.frame_id = 'map'
    full = Marker(ns='detection', text='', points=[Point(x=1.0)], texture_resource='r',
                  mesh_resource='m', uv_coordinates=[UVCoordinate(u=1.0)])
    full.texture.data = b'\x07\x08\x09'
    full.mesh_file.data = b'\x01'
    return [serialize_message(MarkerArray(markers=batch))
            for batch in ([], [bare], [full], [bare, full, bare], [full, full])]


@pytest.mark.parametrize('index', range(5))
def test_every_truncation_raises_value_error(index):
    data = _samples()[index]
    decode_marker_array(data)
    for length in range(len(data)):
        with pytest.raises(ValueError):
            decode_marker_array(data[:length])
    # between processes Fast DDS pads the payload to a multiple of 4 bytes: padding, no more
    padding = -(len(data) - 4) % 4
    assert padding > 0 or index == 0     # the last marker ends on a bool: padded
    assert decode_marker_array(data + b'\x00' * padding) == decode_marker_array(data)
    for extra in (b'\x00' * (padding + 1), b'\x00' * (padding + 4), b'\xff' * (padding + 8)):
        with pytest.raises(ValueError, match='after the last marker'):
            decode_marker_array(data + extra)


def _read_or_value_error(data: bytes) -> Optional[WireMarkerArray]:
    """Return decode_marker_array(data), or None when it raises ValueError."""
    try:
        return decode_marker_array(data)
    except ValueError:
        return None


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_crash(data):
    _read_or_value_error(data)
    _read_or_value_error(b'\x00\x01\x00\x00' + data)


@settings(max_examples=400, deadline=None)
@given(index=st.integers(0, 4), flips=st.lists(st.tuples(st.integers(0, 10 ** 6),
                                                         st.integers(0, 255)), max_size=4))
def test_corrupted_bytes_raise_value_error_or_read_what_rclpy_reads(index, flips):
    """A corrupted array is refused, or read as rclpy reads it; never read where rclpy refuses."""
    data = bytearray(_samples()[index])
    for position, value in flips:
        data[position % len(data)] = value
    got = _read_or_value_error(bytes(data))
    try:
        msg = deserialize_message(bytes(data), MarkerArray)
    except Exception:  # noqa: B902 - rclpy raises several kinds
        msg = None
    if got is not None:
        assert msg is not None, 'read bytes that rclpy refuses'
        assert_same_markers(got, msg)


def test_strings_read_as_rclpy_reads_them():
    """A NUL byte cuts a string there, invalid UTF-8 becomes U+FFFD, as in rclpy."""
    marker = Marker(ns=STRIKE, id=2, type=Marker.CYLINDER)
    marker.header.frame_id = 'map'
    data = serialize_message(MarkerArray(markers=[marker]))
    data = data.replace(b'strike\x00', b'str\x00ke\x00').replace(b'map\x00', b'm\xffp\x00')
    got = decode_marker_array(data)
    assert_same_markers(got, deserialize_message(data, MarkerArray))
    assert (got.markers[0].ns, got.markers[0].header.frame_id) == ('str', 'm\ufffdp')


@pytest.mark.parametrize('value', [2, 128, 255])
@pytest.mark.parametrize('points', [0, 2])
def test_a_bool_byte_other_than_0_or_1_reads_as_rclpy_reads_it(value, points):
    """Any byte but 0 is True to rclpy: such an array is read as rclpy reads it."""
    marker = Marker(ns=STRIKE, type=Marker.CYLINDER, action=Marker.ADD)
    marker.header.frame_id = 'map'
    marker.scale.x = marker.scale.y = 160.0
    marker.points = [Point(x=1.0)] * points       # the long way past frame_locked too
    data = bytearray(serialize_message(MarkerArray(markers=[marker])))
    # frame_locked at payload offset 152: the count 4, the header 13 (+ 3 padding), ns 11
    # (+ 1), id, type, action 12 (+ 4), pose and scale 80, colour 16, lifetime 8; the
    # last byte is mesh_use_embedded_materials
    for where, field in ((4 + 152, 'frame_locked'),
                         (len(data) - 1, 'mesh_use_embedded_materials')):
        changed = bytearray(data)
        changed[where] = value
        msg = deserialize_message(bytes(changed), MarkerArray)
        assert getattr(msg.markers[0], field) is True
        assert_same_markers(decode_marker_array(bytes(changed)), msg)


def test_bad_bytes_name_what_is_wrong():
    bare = serialize_message(MarkerArray(markers=[Marker(ns=STRIKE)]))
    with pytest.raises(ValueError, match='MarkerArray CDR is truncated: 2 bytes'):
        decode_marker_array(bare[:2])
    with pytest.raises(ValueError, match=r'encapsulation 0x0007 \(CDR2_LE\)'):
        decode_marker_array(b'\x00\x07\x00\x00' + bare[4:])
    with pytest.raises(ValueError, match='1000 markers need at least'):
        decode_marker_array(bare[:4] + struct.pack('<I', 1000) + bare[8:])
    with pytest.raises(ValueError, match=r'markers\[0\]\.ns is not NUL-terminated'):
        decode_marker_array(bare.replace(b'strike\x00', b'strikes'))
    with pytest.raises(TypeError):
        decode_marker_array('not bytes')


class MarkerCdr:
    """A field-by-field CDR writer of MarkerArrays in either byte order (an oracle)."""

    def __init__(self, order: str) -> None:
        """Start an empty payload in byte order ``order``."""
        self.order = order
        self.payload = bytearray()

    def put(self, fmt: str, *values) -> None:
        size = struct.calcsize(fmt.lstrip('0123456789')[0])
        self.payload += bytes(-len(self.payload) % size)
        self.payload += struct.pack(self.order + fmt, *values)

    def string(self, text: str) -> None:
        data = text.encode('utf-8') + b'\x00'
        self.put('I', len(data))
        self.payload += data

    def array(self, msg: MarkerArray) -> bytes:
        """Return the CDR bytes of ``msg``."""
        self.put('I', len(msg.markers))
        for m in msg.markers:
            self.put('iI', m.header.stamp.sec, m.header.stamp.nanosec)
            self.string(m.header.frame_id)
            self.string(m.ns)
            self.put('iii', m.id, m.type, m.action)
            o = m.pose.orientation
            self.put('10d', m.pose.position.x, m.pose.position.y, m.pose.position.z,
                     o.x, o.y, o.z, o.w, m.scale.x, m.scale.y, m.scale.z)
            self.put('4f', m.color.r, m.color.g, m.color.b, m.color.a)
            self.put('iI', m.lifetime.sec, m.lifetime.nanosec)
            self.put('B', m.frame_locked)
            self.put('I', len(m.points))
            for p in m.points:
                self.put('3d', p.x, p.y, p.z)
            self.put('I', len(m.colors))
            for c in m.colors:
                self.put('4f', c.r, c.g, c.b, c.a)
            self.string(m.texture_resource)
            self.put('iI', m.texture.header.stamp.sec, m.texture.header.stamp.nanosec)
            self.string(m.texture.header.frame_id)
            self.string(m.texture.format)
            self.put('I', len(m.texture.data))
            self.payload += bytes(m.texture.data)
            self.put('I', len(m.uv_coordinates))
            for uv in m.uv_coordinates:
                self.put('2f', uv.u, uv.v)
            self.string(m.text)
            self.string(m.mesh_resource)
            self.string(m.mesh_file.filename)
            self.put('I', len(m.mesh_file.data))
            self.payload += bytes(m.mesh_file.data)
            self.put('B', m.mesh_use_embedded_materials)
        kind = b'\x00\x01' if self.order == '<' else b'\x00\x00'
        return kind + b'\x00\x00' + bytes(self.payload)


@SETTINGS
@given(st.lists(markers(), max_size=4))
def test_big_endian_reads_as_little_endian(batch):
    """The oracle writes rclpy's layout (its bytes read alike); big-endian ones read the same."""
    msg = MarkerArray(markers=batch)
    little = MarkerCdr('<').array(msg)
    assert len(little) == len(serialize_message(msg))
    reference = deserialize_message(little, MarkerArray)
    assert_same_markers(decode_marker_array(little), reference)
    assert_same_markers(decode_marker_array(MarkerCdr('>').array(msg)), reference)


def _threat_marker(ns, marker_id, kind, action, frame, x, y, dx, dy) -> Marker:
    m = Marker(ns=ns, id=marker_id, type=kind, action=action)
    m.header.frame_id = frame
    m.pose.position.x, m.pose.position.y = x, y
    m.scale.x, m.scale.y = dx, dy
    return m


threat_markers = st.builds(
    _threat_marker, st.sampled_from([STRIKE, DETECTION, 'strik', '']), st.integers(0, 3),
    st.sampled_from([Marker.CYLINDER, Marker.CUBE]),
    st.sampled_from([Marker.ADD, Marker.DELETE, Marker.DELETEALL, 7]),
    st.sampled_from(['map', 'odom', 'mäp']),
    doubles, st.floats(-2000.0, 2000.0), doubles, st.sampled_from([80.0, 80.0005, 81.0]))


@SETTINGS
@given(st.lists(st.lists(threat_markers, max_size=6), min_size=1, max_size=3))
def test_the_threat_sets_are_those_of_rclpys_messages(arrays):
    """What the replanner makes of the bytes: the same threats, the same rejections."""
    ours, theirs = {}, {}
    for batch in arrays:
        data = serialize_message(MarkerArray(markers=batch))
        ours, rejected = apply_marker_array(ours, decode_marker_array(data), 'map', 8)
        theirs, rejected_rclpy = apply_marker_array(
            theirs, deserialize_message(data, MarkerArray), 'map', 8)
        assert ours == theirs
        assert [str(r) for r in rejected] == [str(r) for r in rejected_rclpy]
