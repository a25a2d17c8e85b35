"""
Tests of ``formation_planner_ros.ros.path_wire`` against rclpy's own serialisation.

The reference is a ``nav_msgs/Path`` built the slow way (one ``PoseStamped``
per pose) and ``rclpy.serialization.serialize_message`` /
``deserialize_message``. ``serialize_message`` leaves the alignment padding
bytes of its buffer uninitialised (they were seen non-zero), so the bytes are
compared byte for byte everywhere except at the padding positions, which a
naive pose-by-pose CDR writer in this file (an independent oracle) marks;
``encode_path``'s own padding must be zero. The last test sends the bytes over
Fast DDS (localhost only) to a normal and a raw subscriber.
"""

import math
import struct
import time
from typing import Callable, List, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from formation_planner_ros.ros.conversions import (
    MessageError, path_bytes_to_arrays, path_start_ns, path_to_arrays)
from formation_planner_ros.ros.path_wire import (
    _encode, CDR_LE_HEADER, decode_path, decode_path_doubles, direction_quaternions, encode_path,
    encode_paths,
    MAX_STAMP_NS, NS_PER_S, PathArrays, yaw_quaternions)
from geometry_msgs.msg import PoseStamped
from hypothesis import example, given, HealthCheck, settings, strategies as st
from nav_msgs.msg import Path
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
import rclpy.time

#: Frame ids of 0..17 characters, odd and even UTF-8 byte lengths, non-ASCII ones.
FRAMES = ['', 'a', 'ab', 'abc', 'map', 'odom', 'world', 'uav1/base', 'x' * 16, 'y' * 17,
          'wörld', 'карта', '地图', '🛩', 'é' * 9, 'uav12_odom_frame']
#: Doubles that must survive exactly: signed zeros, extremes, subnormals, inf, NaN.
SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 1e300, -1e300, 1.7976931348623157e308,
                    -1.7976931348623157e308, 5e-324, -5e-324, 2.2250738585072014e-308,
                    math.inf, -math.inf, math.nan, 1234567.891, -0.1])

frame_ids = st.one_of(
    st.sampled_from(FRAMES),
    st.text(st.characters(blacklist_categories=('Cs',), blacklist_characters='\x00'),
            max_size=17))
stamps = st.one_of(st.sampled_from([0, 1, NS_PER_S - 1, NS_PER_S, MAX_STAMP_NS]),
                   st.integers(0, MAX_STAMP_NS))
sizes = st.one_of(st.integers(0, 12), st.integers(13, 400))
SETTINGS = settings(max_examples=80, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


# ------------------------------------------------------------------------ oracles


def random_poses(seed: int, n: int,
                 nan: bool = True) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return random pose stamps [ns] (n,), positions [m] (n, 3), quaternions (n, 4)."""
    rng = np.random.default_rng(seed)
    stamps_ns = rng.integers(0, MAX_STAMP_NS, n, endpoint=True)
    stamps_ns[rng.random(n) < 0.1] = 0
    scale = rng.choice([0.0, 1e-300, 1.0, 1e3, 1e6, 1e300], size=(n, 7))
    values = rng.normal(size=(n, 7)) * scale
    special = SPECIAL if nan else SPECIAL[~np.isnan(SPECIAL)]
    pick = rng.random((n, 7)) < 0.15
    values[pick] = rng.choice(special, size=int(pick.sum()))
    return stamps_ns, values[:, :3].copy(), values[:, 3:].copy()


def time_msg(stamp_ns: int) -> Time:
    """Return ``stamp_ns`` [ns] as a ``builtin_interfaces/Time``, the way rclpy does."""
    return rclpy.time.Time(nanoseconds=int(stamp_ns)).to_msg()


def slow_path(frame_id: str, stamp_ns: int, pose_stamp_ns, xyz, quat,
              pose_frames: Optional[Sequence[str]] = None) -> Path:
    """Return the Path built the slow way: one PoseStamped object per pose."""
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = time_msg(stamp_ns)
    poses = []
    for i in range(len(pose_stamp_ns)):
        pose = PoseStamped()
        pose.header.frame_id = frame_id if pose_frames is None else pose_frames[i]
        pose.header.stamp = time_msg(pose_stamp_ns[i])
        p = pose.pose.position
        p.x, p.y, p.z = (float(v) for v in xyz[i])
        q = pose.pose.orientation
        q.x, q.y, q.z, q.w = (float(v) for v in quat[i])
        poses.append(pose)
    path.poses = poses
    return path


class NaiveCdr:
    """A pose-by-pose little-endian CDR writer that zeroes and records its padding."""

    def __init__(self) -> None:
        """Start an empty payload."""
        self.payload = bytearray()
        self.padding: List[int] = []

    def _put(self, fmt: str, value) -> None:
        size = struct.calcsize(fmt)
        while len(self.payload) % size:
            self.padding.append(len(self.payload))
            self.payload.append(0)
        self.payload += struct.pack('<' + fmt, value)

    def time(self, stamp_ns: int) -> None:
        """Write a builtin_interfaces/Time."""
        sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
        self._put('i', sec)
        self._put('I', nanosec)

    def string(self, text: str) -> None:
        """Write a string: length with the NUL, bytes, NUL."""
        data = text.encode('utf-8') + b'\x00'
        self._put('I', len(data))
        self.payload += data

    def path(self, frame_id, stamp_ns, pose_stamp_ns, xyz, quat, pose_frames=None) -> bytes:
        """Return the CDR bytes of a Path; ``self.padding`` then lists its padding."""
        self.time(stamp_ns)
        self.string(frame_id)
        self._put('I', len(pose_stamp_ns))
        for i in range(len(pose_stamp_ns)):
            self.time(pose_stamp_ns[i])
            self.string(frame_id if pose_frames is None else pose_frames[i])
            for v in list(xyz[i]) + list(quat[i]):
                self._put('d', float(v))
        return CDR_LE_HEADER + bytes(self.payload)

    def padding_mask(self) -> np.ndarray:
        """Return a boolean mask of the padding bytes of the whole buffer (header included)."""
        mask = np.zeros(4 + len(self.payload), dtype=bool)
        mask[np.array(self.padding, dtype=int) + 4] = True
        return mask


def assert_same_cdr(ours: bytes, reference: bytes, oracle: NaiveCdr,
                    zero_padding: bool = True) -> None:
    """Assert ``ours`` equals ``reference`` outside the oracle's padding (zeros there)."""
    assert len(ours) == len(reference) == 4 + len(oracle.payload)
    mask = oracle.padding_mask()
    a = np.frombuffer(ours, dtype=np.uint8)
    b = np.frombuffer(reference, dtype=np.uint8)
    differ = np.flatnonzero((a != b) & ~mask)
    assert differ.size == 0, f'bytes differ at {differ[:10].tolist()}'
    if zero_padding:
        assert not a[mask].any(), 'encode_path wrote non-zero padding'


def bits(array: np.ndarray) -> np.ndarray:
    """Return the raw bits of a float64 array (NaN, -0.0 compared exactly)."""
    return np.ascontiguousarray(array, dtype=np.float64).view(np.uint64)


def assert_arrays(got: PathArrays, frame_id: str, stamp_ns: int, pose_stamp_ns, xyz, quat,
                  pose_frame_ids: Optional[tuple]) -> None:
    """Assert that decoded arrays are exactly these values (bit for bit)."""
    assert got.frame_id == frame_id
    assert got.stamp_ns == stamp_ns and isinstance(got.stamp_ns, int)
    assert got.pose_stamp_ns.dtype == np.int64
    np.testing.assert_array_equal(got.pose_stamp_ns, np.asarray(pose_stamp_ns, np.int64))
    assert got.xyz.shape == (len(pose_stamp_ns), 3) and got.xyz.dtype == np.float64
    assert got.quat_xyzw.shape == (len(pose_stamp_ns), 4)
    np.testing.assert_array_equal(bits(got.xyz), bits(np.reshape(xyz, (-1, 3))))
    np.testing.assert_array_equal(bits(got.quat_xyzw), bits(np.reshape(quat, (-1, 4))))
    assert got.pose_frame_ids == pose_frame_ids


# ---------------------------------------------------------------------- encoding


@SETTINGS
@given(frame_id=frame_ids, pose_frame=st.one_of(st.none(), frame_ids), stamp_ns=stamps,
       n=sizes, seed=st.integers(0, 2 ** 32 - 1))
def test_encode_equals_serialize_message(frame_id, pose_frame, stamp_ns, n, seed):
    pose_stamp_ns, xyz, quat = random_poses(seed, n)
    ours = encode_path(frame_id, stamp_ns, pose_stamp_ns, xyz, quat, pose_frame)
    frames = [pose_frame or frame_id] * n
    reference = serialize_message(slow_path(frame_id, stamp_ns, pose_stamp_ns, xyz, quat,
                                            frames))
    oracle = NaiveCdr()
    assert oracle.path(frame_id, stamp_ns, pose_stamp_ns, xyz, quat, frames) == ours
    assert_same_cdr(ours, reference, oracle)
    # rclpy reads the bytes back to the same message (re-serialised: NaN != NaN in msg ==).
    assert_same_cdr(serialize_message(deserialize_message(ours, Path)), reference, oracle,
                    zero_padding=False)


@SETTINGS
@given(frame_id=frame_ids, pose_frame=st.one_of(st.none(), frame_ids),
       heads=st.lists(stamps, max_size=5), data=st.data(), seed=st.integers(0, 2 ** 32 - 1))
def test_encode_paths_equals_serialize_message_of_every_path(
        frame_id, pose_frame, heads, data, seed):
    counts = data.draw(st.lists(st.one_of(st.integers(0, 3), st.integers(4, 60)),
                                min_size=len(heads), max_size=len(heads)))
    pose_stamp_ns, xyz, quat = random_poses(seed, sum(counts))
    ours = encode_paths(frame_id, heads, pose_stamp_ns, xyz, quat, counts, pose_frame)
    assert len(ours) == len(heads)
    lo = 0
    for data_i, stamp_ns, n in zip(ours, heads, counts):
        part = slice(lo, lo + n)
        lo += n
        frames = [pose_frame or frame_id] * n
        reference = serialize_message(slow_path(frame_id, stamp_ns, pose_stamp_ns[part],
                                                xyz[part], quat[part], frames))
        oracle = NaiveCdr()
        assert oracle.path(frame_id, stamp_ns, pose_stamp_ns[part], xyz[part], quat[part],
                           frames) == data_i
        assert_same_cdr(data_i, reference, oracle)


@pytest.mark.parametrize('sizes, heads', [([2, 2], [1, 2]), ([3], [1, 2]), ([-1, 4], [1, 2]),
                                          ([3, 2], [1])])
def test_encode_paths_refuses_sizes_that_do_not_split_the_poses(sizes, heads):
    stamps_ns, xyz, quat = random_poses(1, 3, nan=False)
    with pytest.raises(ValueError, match='sizes .* of the 3 pose stamps'):
        encode_paths('map', heads, stamps_ns, xyz, quat, sizes)


@pytest.mark.parametrize('frame_id,n', [('map', 301), ('', 1), ('abcde', 2), ('wörld', 10_000),
                                        ('a' * 17, 10_000)])
def test_encode_equals_serialize_message_large(frame_id, n):
    pose_stamp_ns, xyz, quat = random_poses(n, n)
    ours = encode_path(frame_id, 1_700_000_000 * NS_PER_S, pose_stamp_ns, xyz, quat)
    path = slow_path(frame_id, 1_700_000_000 * NS_PER_S, pose_stamp_ns, xyz, quat)
    oracle = NaiveCdr()
    oracle.path(frame_id, 1_700_000_000 * NS_PER_S, pose_stamp_ns, xyz, quat)
    assert_same_cdr(ours, serialize_message(path), oracle)
    back = deserialize_message(ours, Path)
    assert len(back.poses) == n and back.header.frame_id == frame_id
    assert_same_cdr(serialize_message(back), ours, oracle, zero_padding=False)


def test_first_pose_differs_in_size_from_the_others():
    """The first pose starts 4 mod 8 and may be 4 bytes longer or shorter than the rest."""
    one = np.zeros((3, 3))
    quat = yaw_quaternions(np.zeros(3))
    lengths = {}
    for frame_id, pose_frame in (('abc', 'a'), ('abcd', 'a'), ('abcd', 'abcde'), ('', '')):
        data = encode_path(frame_id, 0, [0, 1, 2], one, quat, pose_frame)
        reference = serialize_message(slow_path(frame_id, 0, [0, 1, 2], one, quat,
                                                [pose_frame or frame_id] * 3))
        assert len(data) == len(reference)
        lengths[frame_id, pose_frame] = len(data)
    # 'abcd' header: poses start at 24 (8-aligned); 'abc' header: at 20 (4 mod 8).
    assert lengths['abc', 'a'] == 4 + 20 + 20 + 56 + 2 * (16 + 56)
    assert lengths['abcd', 'a'] == 4 + 24 + 3 * (16 + 56)
    assert lengths['abcd', 'abcde'] == 4 + 24 + 3 * (24 + 56)


def test_xy_positions_get_zero_z():
    stamps_ns, xyz, quat = random_poses(3, 20, nan=False)
    assert encode_path('map', 5, stamps_ns, xyz[:, :2], quat) == encode_path(
        'map', 5, stamps_ns, np.column_stack([xyz[:, :2], np.zeros(20)]), quat)


def test_accepts_lists_and_empty_inputs():
    data = encode_path('map', 7, [], [], [])
    assert data == serialize_message(slow_path('map', 7, [], [], []))
    assert len(decode_path(data)) == 0
    listed = encode_path('map', 7, [1, 2], [[1.0, 2.0, 3.0], [4, 5, 6]], [[0, 0, 0, 1]] * 2)
    assert listed == encode_path('map', 7, np.array([1, 2], np.uint32),
                                 np.array([[1.0, 2, 3], [4, 5, 6]]), yaw_quaternions([0, 0]))


def test_yaw_quaternions():
    yaw = np.array([0.0, 0.5, -1.0, math.pi, -math.pi, 3.0])
    quat = yaw_quaternions(yaw)
    assert quat.shape == (6, 4)
    for (x, y, z, w), angle in zip(quat, yaw):
        assert (x, y) == (0.0, 0.0)
        assert z == math.sin(0.5 * angle) and w == math.cos(0.5 * angle)
        assert math.isclose(math.atan2(2.0 * w * z, 1.0 - 2.0 * z * z),
                            math.atan2(math.sin(angle), math.cos(angle)), abs_tol=1e-12)
    assert yaw_quaternions(0.25).shape == (1, 4)


def test_direction_quaternions_are_the_yaw_quaternions_of_the_directions():
    rng = np.random.default_rng(5)
    angle = np.concatenate([rng.uniform(-math.pi, math.pi, 2000),
                            [0.0, math.pi / 2, -math.pi / 2, math.pi, -math.pi,
                             math.pi - 1e-12, -math.pi + 1e-12, 1e-300]])
    direction = np.column_stack([np.cos(angle), np.sin(angle)])
    direction[-8:-3] = [[1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [-1.0, 0.0], [-1.0, -0.0]]
    quat = direction_quaternions(direction)
    expected = yaw_quaternions(np.arctan2(direction[:, 1], direction[:, 0]))
    assert np.all(quat[:, :2] == 0.0)
    assert np.all(quat[:, 3] >= 0.0)
    assert np.allclose(quat, expected, rtol=0.0, atol=4e-16)
    assert np.allclose(np.einsum('ij,ij->i', quat, quat), 1.0, rtol=0.0, atol=1e-15)
    assert direction_quaternions(np.zeros((0, 2))).shape == (0, 4)


# -------------------------------------------------------------------------- stamps


@pytest.mark.parametrize('stamp_ns', [0, 1, 999_999_999, NS_PER_S, 1_700_000_000_123_456_789,
                                      MAX_STAMP_NS])
def test_stamps_convert_exactly_like_rclpy(stamp_ns):
    msg = rclpy.time.Time(nanoseconds=stamp_ns).to_msg()
    data = encode_path('map', stamp_ns, [stamp_ns], [[0.0, 0.0]], [[0, 0, 0, 1]])
    assert struct.unpack_from('<iI', data, 4) == (msg.sec, msg.nanosec)
    got = decode_path(data)
    assert got.stamp_ns == stamp_ns and int(got.pose_stamp_ns[0]) == stamp_ns
    assert rclpy.time.Time.from_msg(msg).nanoseconds == stamp_ns


@pytest.mark.parametrize('stamp_ns', [-1, -NS_PER_S, MAX_STAMP_NS + 1, 2 ** 63])
def test_out_of_range_stamps_are_refused(stamp_ns):
    if stamp_ns < 0:  # rclpy's convention: negative times are refused
        with pytest.raises(ValueError):
            rclpy.time.Time(nanoseconds=stamp_ns)
    with pytest.raises(ValueError, match='stamp_ns'):
        encode_path('map', stamp_ns, [0], [[0.0, 0.0]], [[0, 0, 0, 1]])
    pose_stamps = np.array([0, stamp_ns], dtype=np.uint64 if stamp_ns >= 2 ** 63 else np.int64)
    with pytest.raises(ValueError, match=r'pose_stamp_ns\[1\]'):
        encode_path('map', 0, pose_stamps, [[0.0, 0.0]] * 2, [[0, 0, 0, 1]] * 2)


@pytest.mark.parametrize('kwargs,match', [
    ({'stamp_ns': 1.5}, 'stamp_ns must be an integer'),
    ({'stamp_ns': True}, 'bool'),
    ({'pose_stamp_ns': [0.0, 1.0]}, 'integers'),
    ({'pose_stamp_ns': [[0, 1]]}, 'shape'),
    ({'xyz': np.zeros((2, 4))}, 'xyz must have shape'),
    ({'xyz': np.zeros((3, 3))}, 'xyz must have shape'),
    ({'xyz': [['a', 'b', 'c']] * 2}, 'xyz'),
    ({'quat_xyzw': np.zeros((2, 3))}, 'quat_xyzw must have shape'),
    ({'frame_id': 'ma\x00p'}, 'NUL'),
    ({'frame_id': None}, 'frame_id must be a str'),
    ({'frame_id': '\ud800'}, 'UTF-8'),
    ({'pose_frame_id': 'a\x00'}, 'NUL'),
    ({'pose_frame_id': 3}, 'pose_frame_id must be a str'),
])
def test_encode_refuses_bad_input(kwargs, match):
    args = {'frame_id': 'map', 'stamp_ns': 0, 'pose_stamp_ns': [0, 1],
            'xyz': np.zeros((2, 3)), 'quat_xyzw': np.zeros((2, 4))}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        encode_path(**args)


# ------------------------------------------------------------------------- decoding


@SETTINGS
@given(frame_id=frame_ids, stamp_ns=stamps, n=sizes, seed=st.integers(0, 2 ** 32 - 1),
       pose_frames=st.one_of(st.none(), st.lists(frame_ids, min_size=1, max_size=4)),
       same_length=st.booleans())
def test_decode_serialize_message(frame_id, stamp_ns, n, seed, pose_frames, same_length):
    """Decode rclpy's bytes, shared pose frames (fast path) or mixed ones (either path)."""
    pose_stamp_ns, xyz, quat = random_poses(seed, n)
    rng = np.random.default_rng(seed)
    if pose_frames is None:
        frames = [frame_id] * n
    else:
        if same_length:  # equal byte lengths but different ids: the vectorised reader
            width = max(len(f.encode()) for f in pose_frames)
            pose_frames = [f + 'z' * (width - len(f.encode())) for f in pose_frames]
        frames = [pose_frames[k] for k in rng.integers(0, len(pose_frames), n)]
    reference = serialize_message(slow_path(frame_id, stamp_ns, pose_stamp_ns, xyz, quat,
                                            frames))
    expected = None if all(f == frame_id for f in frames) else tuple(frames)
    got = decode_path(reference)
    assert_arrays(got, frame_id, stamp_ns, pose_stamp_ns, xyz, quat, expected)
    assert got.frame_ids() == tuple(frames)
    assert got.xyz.flags.writeable and got.quat_xyzw.flags.writeable   # copies, not the bytes
    # the poses as one array of seven doubles, for readers that copy out what they need
    frame, stamp, stamps_ns, doubles, pose_ids = decode_path_doubles(reference)
    assert (frame, stamp, pose_ids) == (got.frame_id, got.stamp_ns, got.pose_frame_ids)
    np.testing.assert_array_equal(stamps_ns, got.pose_stamp_ns)
    np.testing.assert_array_equal(doubles, np.hstack([got.xyz, got.quat_xyzw]))
    assert decode_path(bytearray(reference)) == got
    assert decode_path(memoryview(reference)) == got


@pytest.mark.parametrize('frames', [
    ['a', 'bb', 'a'], ['', 'map'], ['map', 'map', 'odom1'], ['uav1', 'uav2', 'uav3'],
    ['地图', 'map', '地图'], ['', '', 'x'], ['map'] * 5 + ['odom'], ['odom'] + ['map'] * 5])
def test_decode_paths_whose_poses_have_different_frames(frames):
    n = len(frames)
    pose_stamp_ns, xyz, quat = random_poses(n, n)
    reference = serialize_message(slow_path('map', 42, pose_stamp_ns, xyz, quat, frames))
    got = decode_path(reference)
    expected = None if set(frames) == {'map'} else tuple(frames)
    assert_arrays(got, 'map', 42, pose_stamp_ns, xyz, quat, expected)


@SETTINGS
@given(frame_id=frame_ids, pose_frame=st.one_of(st.none(), frame_ids), stamp_ns=stamps,
       n=sizes, seed=st.integers(0, 2 ** 32 - 1))
def test_decode_encode_round_trip(frame_id, pose_frame, stamp_ns, n, seed):
    pose_stamp_ns, xyz, quat = random_poses(seed, n)
    data = encode_path(frame_id, stamp_ns, pose_stamp_ns, xyz, quat, pose_frame)
    expected = None if not pose_frame or pose_frame == frame_id or n == 0 else (
        (pose_frame,) * n)
    got = decode_path(data)
    assert_arrays(got, frame_id, stamp_ns, pose_stamp_ns, xyz, quat, expected)
    assert encode_path(got.frame_id, got.stamp_ns, got.pose_stamp_ns, got.xyz, got.quat_xyzw,
                       pose_frame) == data


def test_decode_big_endian():
    """Big-endian CDR (encapsulation 00 00): rclpy reads it; so does decode_path."""
    pose_stamp_ns, xyz, quat = random_poses(11, 7)
    for frame_id, pose_frame in (('map', None), ('ab', 'odom')):
        data = _encode('>', frame_id, 5 * NS_PER_S + 7, pose_stamp_ns, xyz, quat, pose_frame)
        assert data[:4] == b'\x00\x00\x00\x00'
        little = encode_path(frame_id, 5 * NS_PER_S + 7, pose_stamp_ns, xyz, quat, pose_frame)
        oracle = NaiveCdr()
        oracle.path(frame_id, 5 * NS_PER_S + 7, pose_stamp_ns, xyz, quat,
                    [pose_frame or frame_id] * 7)
        assert_same_cdr(serialize_message(deserialize_message(data, Path)), little, oracle,
                        zero_padding=False)
        assert decode_path(data) == decode_path(little)


def test_path_bytes_to_arrays_reads_big_endian_as_little_endian():
    """The raw reader converts the byte order once; big-endian poses read as little-endian."""
    stamps_ns = np.sort(random_poses(3, 9)[0])
    xyz = np.random.default_rng(3).uniform(-500.0, 500.0, (9, 3))
    quat = yaw_quaternions(np.linspace(-3.0, 3.0, 9))
    big = path_bytes_to_arrays(_encode('>', 'map', 7, stamps_ns, xyz, quat, None))
    little = path_bytes_to_arrays(encode_path('map', 7, stamps_ns, xyz, quat))
    assert big[:2] == little[:2] == ('map', int(stamps_ns[0]))
    for got, want in zip(big[2:], little[2:]):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_allclose(big[4], np.linspace(-3.0, 3.0, 9), rtol=0, atol=1e-12)


def test_path_arrays_checks_shapes_and_compares_values():
    arrays = decode_path(encode_path('map', 1, [2], [[1.0, 2.0, math.nan]], [[0, 0, 0, 1]]))
    assert arrays == decode_path(encode_path('map', 1, [2], [[1.0, 2.0, math.nan]],
                                             [[0, 0, 0, 1]]))
    assert arrays != decode_path(encode_path('map', 1, [2], [[1.0, 2.5, 0.0]], [[0, 0, 0, 1]]))
    with pytest.raises(ValueError, match='shapes'):
        PathArrays('map', 0, np.zeros(2, np.int64), np.zeros((2, 2)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match='frame ids'):
        PathArrays('map', 0, np.zeros(1, np.int64), np.zeros((1, 3)), np.zeros((1, 4)),
                   ('a', 'b'))


# ----------------------------------------------------------------------- bad input


def _samples() -> List[bytes]:
    """Return valid Path bytes of several layouts (uniform and mixed pose frames)."""
    out = []
    for k, (frame_id, frames) in enumerate([('map', None), ('', ['a', 'bb', 'a']),
                                            ('abcde', ['abcde'] * 3), ('wörld', ['x', 'y'])]):
        n = 3 if frames is None else len(frames)
        pose_stamp_ns, xyz, quat = random_poses(k, n)
        out.append(serialize_message(slow_path(frame_id, 9, pose_stamp_ns, xyz, quat, frames)))
    out.append(encode_path('map', 9, [], [], []))
    return out


@pytest.mark.parametrize('index', range(5))
def test_every_truncation_raises_value_error(index):
    data = _samples()[index]
    decode_path(data)
    for length in range(len(data)):
        with pytest.raises(ValueError):
            decode_path(data[:length])
    for extra in (b'\x00', b'\x00' * 4, b'\xff' * 8):
        with pytest.raises(ValueError, match='after the last pose'):
            decode_path(data + extra)


def _decode_or_value_error(data: bytes) -> Optional[PathArrays]:
    """Return decode_path(data), or None when it raises ValueError (anything else fails)."""
    try:
        return decode_path(data)
    except ValueError:
        return None


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=300))
def test_random_bytes_never_crash(data):
    _decode_or_value_error(data)
    _decode_or_value_error(CDR_LE_HEADER + data)


@settings(max_examples=300, deadline=None)
@given(index=st.integers(0, 4), flips=st.lists(st.tuples(st.integers(0, 10 ** 6),
                                                         st.integers(0, 255)), max_size=4))
def test_corrupted_bytes_raise_value_error_or_decode_what_rclpy_reads(index, flips):
    data = bytearray(_samples()[index])
    for position, value in flips:
        data[position % len(data)] = value
    got = _decode_or_value_error(bytes(data))
    if got is not None:  # a valid Path: rclpy must read the same one
        msg = deserialize_message(bytes(data), Path)
        assert msg.header.frame_id == got.frame_id
        assert [p.header.frame_id for p in msg.poses] == list(got.frame_ids())
        assert rclpy.time.Time.from_msg(msg.header.stamp).nanoseconds == got.stamp_ns
        values = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z,
                            p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z,
                            p.pose.orientation.w] for p in msg.poses]).reshape(-1, 7)
        np.testing.assert_array_equal(bits(values[:, :3]), bits(got.xyz))
        np.testing.assert_array_equal(bits(values[:, 3:]), bits(got.quat_xyzw))


def _payload(*parts: bytes) -> bytes:
    return CDR_LE_HEADER + b''.join(parts)


@pytest.mark.parametrize('data,match', [
    (b'', 'encapsulation header'),
    (b'\x00\x01\x00', 'encapsulation header'),
    (b'\x00\x07\x00\x00' + bytes(20), r'0x0007 \(CDR2_LE\) is not plain CDR'),
    (b'\x12\x34\x00\x00' + bytes(20), '0x1234'),
    (_payload(bytes(8)), 'header'),
    (_payload(bytes(8), struct.pack('<I', 0), bytes(4)), 'string length 0'),
    (_payload(bytes(8), struct.pack('<I', 2 ** 32 - 1), bytes(8)), 'header.frame_id'),
    (_payload(bytes(8), struct.pack('<I', 4), b'maps', bytes(4)), 'not NUL-terminated'),
    (_payload(bytes(8), struct.pack('<I', 4), b'm\x00p\x00', bytes(4)), 'NUL byte'),
    (_payload(bytes(8), struct.pack('<I', 3), b'\xff\xfe\x00\x00', bytes(4)), 'UTF-8'),
    (_payload(struct.pack('<iII', -1, 0, 1), bytes(8)), 'sec=-1'),
    (_payload(struct.pack('<iII', 0, NS_PER_S, 1), bytes(8)), 'nanosec=1000000000'),
    (_payload(struct.pack('<iII', 0, 0, 1), bytes(4)), 'poses count'),
    (_payload(struct.pack('<iII', 0, 0, 1), bytes(3) + b'\x00', struct.pack('<I', 2 ** 32 - 1)),
     '4294967295 poses need'),
])
def test_bad_bytes_name_what_is_wrong(data, match):
    with pytest.raises(ValueError, match=match):
        decode_path(data)


def test_bad_pose_fields_are_named():
    data = bytearray(encode_path('map', 0, [0, 1, 2], np.zeros((3, 3)), np.zeros((3, 4))))
    # header: 12 + 4 ('map\0'), count at 16, poses from 20 (payload offsets), 72 bytes each
    # after the first (20 + 12 + 4 -> doubles at 40, ends at 96).
    bad = bytearray(data)
    struct.pack_into('<I', bad, 4 + 96 + 4, NS_PER_S + 5)
    with pytest.raises(ValueError, match=r'poses\[1\]\.header\.stamp'):
        decode_path(bytes(bad))
    bad = bytearray(data)
    bad[4 + 96 + 12:4 + 96 + 15] = b'\xc3\x28a'
    with pytest.raises(ValueError, match='UTF-8'):
        decode_path(bytes(bad))
    bad = bytearray(data)
    bad[4 + 96 + 13] = 0
    with pytest.raises(ValueError, match=r'poses\[1\]\.header\.frame_id .* NUL byte'):
        decode_path(bytes(bad))
    bad = bytearray(data)
    struct.pack_into('<I', bad, 4 + 96 + 8, 9)
    with pytest.raises(ValueError, match=r'poses\[1\]'):
        decode_path(bytes(bad))
    with pytest.raises(TypeError):
        decode_path('not bytes')


# ------------------------------------------------------------------------ over DDS

#: Reliable, keep-last, transient-local: the late-joining subscriber still gets the sample.
WIRE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def spin_until(executor, predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    """Spin ``executor`` until ``predicate()`` is true; return False at the deadline [s]."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0.0:
            return bool(predicate())
        executor.spin_once(timeout_sec=min(0.05, remaining))


@pytest.fixture
def context():
    """Yield an initialised rclpy Context of this test; shut it down afterwards."""
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def test_bytes_over_dds_reach_normal_and_raw_subscribers(context):
    topic = '/path_wire_test/planned_path'
    pose_stamp_ns, xyz, quat = random_poses(5, 301, nan=False)
    stamp_ns = 1_700_000_000 * NS_PER_S + 123
    data = encode_path('map', stamp_ns, pose_stamp_ns, xyz, quat, 'uav1/odom')
    reference = slow_path('map', stamp_ns, pose_stamp_ns, xyz, quat, ['uav1/odom'] * 301)
    executor = SingleThreadedExecutor(context=context)
    talker = rclpy.create_node('path_wire_talker', context=context)
    listener = rclpy.create_node('path_wire_listener', context=context)
    try:
        messages, raw = [], []
        listener.create_subscription(Path, topic, messages.append, WIRE_QOS)
        listener.create_subscription(Path, topic, raw.append, WIRE_QOS, raw=True)
        publisher = talker.create_publisher(Path, topic, WIRE_QOS)
        executor.add_node(talker)
        executor.add_node(listener)
        assert spin_until(executor, lambda: publisher.get_subscription_count() >= 2
                          and listener.count_publishers(topic) >= 1), 'no discovery'
        publisher.publish(data)
        assert spin_until(executor, lambda: messages and raw), 'nothing received'
        assert messages[0] == reference
        assert isinstance(raw[0], bytes)
        assert raw[0] == data
        assert_arrays(decode_path(raw[0]), 'map', stamp_ns, pose_stamp_ns, xyz, quat,
                      ('uav1/odom',) * 301)
    finally:
        executor.shutdown()
        talker.destroy_node()
        listener.destroy_node()


# ------------------------------------------------------- reading a raw subscription


def _arrays_or_error(read: Callable) -> Tuple[str, object]:
    try:
        return 'ok', read()
    except MessageError as err:
        return 'error', str(err)


@SETTINGS
@given(n=st.one_of(st.integers(0, 5), st.integers(6, 300)), seed=st.integers(0, 2 ** 32 - 1),
       sorted_stamps=st.booleans(), nan=st.booleans())
def test_path_bytes_to_arrays_reads_what_path_to_arrays_reads(n, seed, sorted_stamps, nan):
    """The raw reader of mock_formation, path_echo and the probe: same arrays, same errors."""
    pose_stamp_ns, xyz, quat = random_poses(seed, n, nan=nan)
    if sorted_stamps:
        pose_stamp_ns = np.sort(pose_stamp_ns)
    rng = np.random.default_rng(seed)
    if n and rng.random() < 0.5:           # mostly well-formed: finite, unit quaternions
        xyz = rng.uniform(-1e4, 1e4, (n, 3))
        yaw = rng.uniform(-math.pi, math.pi, n)
        quat = np.column_stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)])
    msg = slow_path('map', 5, pose_stamp_ns, xyz, quat)
    kind, slow = _arrays_or_error(lambda: (path_start_ns(msg),) + path_to_arrays(msg))
    got_kind, fast = _arrays_or_error(lambda: path_bytes_to_arrays(serialize_message(msg)))
    # what mock_formation reads: the same checks and arrays, no headings
    bare_kind, bare = _arrays_or_error(
        lambda: path_bytes_to_arrays(serialize_message(msg), yaw=False))
    assert got_kind == kind == bare_kind, (slow, fast, bare)
    if kind == 'error':
        assert fast == slow == bare
        return
    assert bare[4] is None and bare[:2] == fast[:2]
    for got, want in zip(bare[2:4], fast[2:4]):
        np.testing.assert_array_equal(got, want)
    frame_id, start_ns, t, xy, yaw = fast
    assert frame_id == 'map' and start_ns == slow[0]
    np.testing.assert_allclose(t, slow[1], rtol=1e-15, atol=0)   # int / int rounds once
    np.testing.assert_array_equal(xy, slow[2])
    np.testing.assert_allclose(yaw, slow[3], rtol=0, atol=1e-12)


def test_path_bytes_to_arrays_reads_huge_finite_poses_as_path_to_arrays():
    """Values whose sums overflow take the long way through the checks, and still pass."""
    xyz = [[1e7, -1e7, 1e308], [-0.8e7, 0.8e7, 0.0], [3.0, 4.0, 0.0]]
    quat = [[0.0, 0.0, 1e200, 1e200], [0.0, 0.0, 1e-5, 0.0], [0.0, 0.0, 0.0, 1.0]]
    msg = slow_path('map', 7, [0, 5, 9], xyz, quat)
    frame_id, start_ns, t, xy, yaw = path_bytes_to_arrays(serialize_message(msg))
    slow_t, slow_xy, slow_yaw = path_to_arrays(msg)
    assert (frame_id, start_ns) == ('map', path_start_ns(msg))
    np.testing.assert_array_equal(t, slow_t)
    np.testing.assert_array_equal(xy, slow_xy)
    np.testing.assert_allclose(yaw, slow_yaw, rtol=0, atol=1e-12)


@pytest.mark.parametrize('x', [1e7 * (1.0 + 1e-15), -1e8, 1e308])
def test_a_position_beyond_the_coordinate_limit_is_refused_by_both_readers(x):
    """As every position the package reads: not a drone's (path_echo printed inf m)."""
    msg = slow_path('map', 7, [0, 5], [[0.0, 0.0, 0.0], [x, 1.0, 0.0]],
                    [[0.0, 0.0, 0.0, 1.0]] * 2)
    for read in (lambda: path_to_arrays(msg),
                 lambda: path_bytes_to_arrays(serialize_message(msg))):
        with pytest.raises(MessageError) as info:
            read()
        assert str(info.value) == f'pose 1: position ({x!r}, 1.0) is beyond +-1e+07 m'


#: A quaternion whose squared norm, summed by numpy, is not below the zero check's
#: 1e-18, while the scalar sum of path_to_arrays is (found by a review's fuzzing).
NEAR_ZERO_QUATERNION = (-5.26669632969592e-10, 2.5156830119502537e-11, 8.117808655258292e-10,
                        2.509941393183303e-10)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1.0, 1.0)] * 4), min_size=1, max_size=6),
       st.floats(0.3, 1.5))
@example([tuple(c * 1e9 for c in NEAR_ZERO_QUATERNION)], 1.0)
def test_quaternions_near_zero_are_judged_as_path_to_arrays_judges_them(directions, scale):
    """Norms about the zero check's 1e-9: the raw reader refuses what path_to_arrays refuses."""
    quat = [[c * scale * 1e-9 for c in d] for d in directions]
    msg = slow_path('map', 0, list(range(len(quat))), [[1.0, 2.0, 0.0]] * len(quat), quat)
    kind, slow = _arrays_or_error(lambda: path_to_arrays(msg))
    got_kind, fast = _arrays_or_error(lambda: path_bytes_to_arrays(serialize_message(msg)))
    assert got_kind == kind, (slow, fast)
    if kind == 'error':
        assert fast == slow


def test_a_stamp_one_nanosecond_back_is_refused_on_any_span():
    """After three years, 1 ns back is no step back in seconds (float64); in ns it is."""
    msg = slow_path('map', 0, [0, 10 ** 17, 10 ** 17 - 1], [[0.0, 0.0, 0.0]] * 3,
                    [[0.0, 0.0, 0.0, 1.0]] * 3)
    assert (10 ** 17 - 1) / 10 ** 9 == 10 ** 17 / 10 ** 9
    for read in (lambda: path_to_arrays(msg),
                 lambda: path_bytes_to_arrays(serialize_message(msg))):
        with pytest.raises(MessageError, match='pose stamps go back in time'):
            read()


def test_path_bytes_to_arrays_names_what_is_wrong():
    """Garbage is a MessageError that says so, not a crash of the subscriber."""
    with pytest.raises(MessageError, match='truncated'):
        path_bytes_to_arrays(b'\x00\x01')
    msg = slow_path('map', 0, [0, 2], [[0, 0, 0], [1, 1, 0]], [[0, 0, 0, 1], [0, 0, 0, 0]])
    with pytest.raises(MessageError, match='pose 1: orientation is a zero quaternion'):
        path_bytes_to_arrays(serialize_message(msg))
    # a z that is not finite (not checked, as path_to_arrays does not) hides no zero quaternion
    msg = slow_path('map', 0, [0, 2, 3], [[0, 0, 0], [1, 1, math.inf], [2, 2, math.nan]],
                    [[0, 0, 0, 1], [0, 0, 0, 1], [0, 0, 0, 0]])
    with pytest.raises(MessageError, match='pose 2: orientation is a zero quaternion'):
        path_bytes_to_arrays(serialize_message(msg))
    with pytest.raises(MessageError, match='pose 2: orientation is a zero quaternion'):
        path_to_arrays(msg)
