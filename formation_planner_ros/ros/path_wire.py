"""
``nav_msgs/msg/Path`` as CDR bytes, encoded and decoded with numpy.

Building a Path message pose by pose in Python (a ``PoseStamped`` object per
pose, then ``serialize_message``) costs tens of microseconds per pose. Here a
whole path is one numpy array laid over the CDR bytes (a structured one to
read, 8-byte words to write), so a path of 300 poses takes a few numpy
operations, and so do the Paths of a whole formation (:func:`encode_paths`:
one array for all their poses).
``Publisher.publish(bytes)``
publishes such bytes as they are, and a ``create_subscription(..., raw=True)``
callback receives them, so nothing else changes on the wire.

The bytes are what ``rclpy.serialization.serialize_message`` produces with
Fast DDS (XCDR1, plain CDR), checked byte for byte in the tests:

- a 4-byte encapsulation header, ``00 01 00 00`` for little endian (the
  decoder also reads big endian ``00 00``; options bytes are ignored);
- every primitive aligned to its size (float64 to 8) relative to the start
  of the payload after that header, not to the start of the buffer;
- a string is a uint32 length that counts the NUL terminator, then the
  UTF-8 bytes and the NUL; a sequence is a uint32 count, then the elements;
- ``builtin_interfaces/Time`` is int32 ``sec`` then uint32 ``nanosec``.

Layout (payload offsets): header ``sec`` 0, ``nanosec`` 4, frame id length
8, its bytes from 12; the pose count at the next multiple of 4; then each
``PoseStamped``: ``sec``, ``nanosec``, frame id length, frame id bytes, the
seven float64 (position x, y, z, orientation x, y, z, w) at the next multiple
of 8. A pose thus ends on a multiple of 8 and every pose but the first starts
on one; the first starts on a multiple of 4 only, so when all poses share one
frame id the first pose can be 4 bytes longer or shorter than the others,
which all have the same size. The padding bytes carry no value:
``serialize_message`` leaves whatever was in its buffer there (seen non-zero
here), this module writes zeros, and the decoder ignores them.

Stamps are integer nanoseconds [ns] here and convert exactly (``sec =
ns // 10**9``, ``nanosec = ns % 10**9``). Like rclpy, which refuses negative
nanoseconds (``rclpy.time.Time(nanoseconds=-1)`` raises ValueError and
``Time.from_msg`` refuses a negative ``sec``), the encoder refuses stamps
below 0 and the decoder refuses a negative ``sec``; both refuse stamps beyond
:data:`MAX_STAMP_NS` (rclpy's ``Time.to_msg`` lets ``sec`` exceed int32,
which ``serialize_message`` then silently wraps to a negative ``sec``), and
the decoder refuses ``nanosec >= 10**9``.

The decoder is stricter than ``deserialize_message`` where that one
silently repairs: a frame id that is not valid UTF-8 (rclpy substitutes
U+FFFD), that holds a NUL byte (rclpy cuts it there) or that lacks its
terminator, and bytes after the last pose, are refused with ValueError; so
are truncated or garbage bytes, always before reading out of bounds. The
encoder refuses frame ids with a NUL byte (``serialize_message`` would cut
them). Positions and orientations are written and read as they are (NaN
included; quaternions are not normalised).
"""

from dataclasses import dataclass
import functools
import operator
import struct
from typing import List, Optional, Sequence, Tuple

from formation_planner_ros.ros.cdr import align, CdrPayload, payload_of
import numpy as np

#: Encapsulation header of plain CDR, little endian, options 0.
CDR_LE_HEADER = b'\x00\x01\x00\x00'
#: Nanoseconds per second.
NS_PER_S = 1_000_000_000
#: Largest stamp a ``builtin_interfaces/Time`` holds [ns] (``sec`` = 2**31 - 1).
MAX_STAMP_NS = (2 ** 31 - 1) * NS_PER_S + NS_PER_S - 1
#: Bytes of a pose's seven float64 (position x, y, z; orientation x, y, z, w).
_POSE_BYTES = 56
#: Smallest CDR size of a PoseStamped [bytes]: stamp, string length, the doubles.
_MIN_POSE_BYTES = 12 + _POSE_BYTES


@dataclass(frozen=True)
class PathArrays:
    """
    A ``nav_msgs/Path`` as arrays.

    ``frame_id`` and ``stamp_ns`` [ns] are the Path header's; row ``i`` of
    ``pose_stamp_ns`` (n,) int64 [ns], ``xyz`` (n, 3) float64 [m] and
    ``quat_xyzw`` (n, 4) float64 describe pose ``i``. ``pose_frame_ids`` is
    ``None`` when every pose's header has ``frame_id``, else the tuple of the
    n per-pose frame ids. Equality compares values (NaN equals NaN).
    """

    frame_id: str
    stamp_ns: int
    pose_stamp_ns: np.ndarray
    xyz: np.ndarray
    quat_xyzw: np.ndarray
    pose_frame_ids: Optional[tuple] = None

    def __post_init__(self) -> None:
        """Check that the fields fit together; raise ValueError if not."""
        shapes = [np.shape(self.pose_stamp_ns), np.shape(self.xyz), np.shape(self.quat_xyzw)]
        n = shapes[0][0] if len(shapes[0]) == 1 else -1
        if shapes != [(n,), (n, 3), (n, 4)]:
            raise ValueError(f'PathArrays: shapes {shapes[0]}, {shapes[1]}, {shapes[2]} '
                             'are not (n,), (n, 3), (n, 4)')
        if self.pose_frame_ids is not None and len(self.pose_frame_ids) != n:
            raise ValueError(f'PathArrays: {len(self.pose_frame_ids)} pose frame ids '
                             f'for {n} poses')

    def __len__(self) -> int:
        """Return the number of poses."""
        return len(self.pose_stamp_ns)

    def frame_ids(self) -> Tuple[str, ...]:
        """Return the frame id of every pose (``frame_id`` n times when they all share it)."""
        if self.pose_frame_ids is None:
            return (self.frame_id,) * len(self)
        return tuple(self.pose_frame_ids)

    def __eq__(self, other) -> bool:
        """Return whether ``other`` is a PathArrays of the same values."""
        if not isinstance(other, PathArrays):
            return NotImplemented
        return (self.frame_id == other.frame_id and self.stamp_ns == other.stamp_ns
                and self.pose_frame_ids == other.pose_frame_ids
                and np.array_equal(self.pose_stamp_ns, other.pose_stamp_ns)
                and np.array_equal(self.xyz, other.xyz, equal_nan=True)
                and np.array_equal(self.quat_xyzw, other.quat_xyzw, equal_nan=True))


def yaw_quaternions(yaw) -> np.ndarray:
    """Return the (n, 4) quaternions ``(x, y, z, w)`` of yaw rotations ``yaw`` (n,) [rad]."""
    half = np.multiply(0.5, yaw, dtype=np.float64).reshape(-1)
    quat = np.zeros((len(half), 4))
    np.sin(half, out=quat[:, 2])
    np.cos(half, out=quat[:, 3])
    return quat


def direction_quaternions(direction) -> np.ndarray:
    """
    Return the (n, 4) quaternions ``(x, y, z, w)`` turning the x axis onto ``direction`` (n, 2).

    ``direction`` holds unit vectors. The result is :func:`yaw_quaternions`
    of their angles (``w >= 0``) to a few ulps, without a sine, cosine or
    arc tangent: from the half-angle formulas, each component from the one
    of the two that is at least ``sqrt(1/2)``, so that none loses precision.
    """
    direction = np.asarray(direction, dtype=np.float64).reshape(-1, 2)
    c, s = direction[:, 0], direction[:, 1]
    quat = np.zeros((len(direction), 4))
    z, w = quat[:, 2], quat[:, 3]
    ahead = c >= 0.0
    np.sqrt(0.5 * (1.0 + c), out=w, where=ahead)
    np.divide(s, 2.0 * w, out=z, where=ahead)
    behind = ~ahead
    np.copysign(np.sqrt(0.5 * (1.0 - c)), s, out=z, where=behind)
    np.divide(s, 2.0 * z, out=w, where=behind)
    return quat


# ------------------------------------------------------------------------- layout


@functools.lru_cache(maxsize=256)
def _pose_dtype(order: str, name_size: int) -> np.dtype:
    """
    Return the structured dtype of a CDR PoseStamped that starts on a multiple of 8.

    ``name_size`` is its frame id's CDR string length (bytes + NUL, >= 1);
    the item size runs to the end of the pose, so consecutive poses of the
    same frame id length are consecutive items. ``order`` is ``'<'`` or
    ``'>'``. Fields (some overlap): ``sec``, ``nanosec``, ``size`` (the
    string length), ``name`` (its bytes without the NUL, absent for an empty
    name), ``nul`` (the terminator), ``tag`` (length, bytes and NUL as one
    void: equal for poses of equal frame ids, compared in one step) and
    ``pose`` (the seven float64).
    """
    doubles = align(12 + name_size, 8)
    names = ['sec', 'nanosec', 'size', 'tag', 'nul', 'pose']
    formats = [order + 'i4', order + 'u4', order + 'u4', f'V{4 + name_size}', 'u1',
               (order + 'f8', (7,))]
    offsets = [0, 4, 8, 8, 12 + name_size - 1, doubles]
    if name_size > 1:
        names.append('name')
        formats.append(('u1', (name_size - 1,)))
        offsets.append(12)
    return np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                     'itemsize': doubles + _POSE_BYTES})


@functools.lru_cache(maxsize=256)
def _first_pose_struct(order: str, name_size: int, phase: int) -> struct.Struct:
    """
    Return the struct of the first PoseStamped, which starts at ``phase`` modulo 8.

    Fields: sec, nanosec, string length, the string (bytes and NUL, padded
    with zeros), the seven float64. Its size is the pose's size in the CDR.
    """
    padding = align(phase + 12 + name_size, 8) - (phase + 12 + name_size)
    return struct.Struct(f'{order}iII{name_size}s{padding}x7d')


def _tag(order: str, name: bytes) -> bytes:
    """Return the ``tag`` bytes (string length, bytes, NUL) of a pose frame id."""
    return struct.pack(f'{order}I', len(name) + 1) + name + b'\x00'


# ------------------------------------------------------------------------- encode


def _name_bytes(name, what: str) -> bytes:
    """Return a frame id as UTF-8 bytes (no NUL); raise ValueError if it cannot be one."""
    if not isinstance(name, str):
        raise ValueError(f'{what} must be a str, got {type(name).__name__}')
    try:
        data = name.encode('utf-8')
    except UnicodeEncodeError as err:
        raise ValueError(f'{what} {name!r} is not encodable as UTF-8: {err}') from None
    if b'\x00' in data:
        raise ValueError(f'{what} {name!r} contains a NUL character, which a CDR string '
                         'cannot carry')
    return data


def _split_stamp(stamp_ns, what: str) -> Tuple[int, int]:
    """Return ``(sec, nanosec)`` of a stamp [ns]; raise ValueError outside 0..MAX_STAMP_NS."""
    if isinstance(stamp_ns, (bool, np.bool_)):
        raise ValueError(f'{what} must be an integer [ns], got a bool')
    try:
        value = operator.index(stamp_ns)
    except TypeError:
        raise ValueError(f'{what} must be an integer [ns], got {stamp_ns!r}') from None
    if not 0 <= value <= MAX_STAMP_NS:
        raise ValueError(f'{what} {value} ns is outside 0..{MAX_STAMP_NS} ns '
                         '(builtin_interfaces/Time, rclpy refuses negative times)')
    return divmod(value, NS_PER_S)


def _stamp_array(pose_stamp_ns) -> np.ndarray:
    """Return the pose stamps [ns] as an (n,) int64 array; raise ValueError if invalid."""
    try:
        stamps = np.asarray(pose_stamp_ns)
    except (OverflowError, TypeError, ValueError) as err:
        raise ValueError(f'pose_stamp_ns is not an array of integers [ns]: {err}') from None
    if stamps.ndim != 1:
        raise ValueError(f'pose_stamp_ns must have shape (n,), got {stamps.shape}')
    if len(stamps) == 0:
        return np.zeros(0, dtype=np.int64)
    if stamps.dtype.kind not in 'iu':
        raise ValueError(f'pose_stamp_ns must hold integers [ns], got dtype {stamps.dtype}')
    wide = stamps.astype(np.int64, copy=False)
    # As uint64, negative stamps (and uint64 ones beyond int64, wrapped) exceed the maximum.
    unsigned = wide.view(np.uint64)
    if unsigned.max() > MAX_STAMP_NS:
        index = int(np.argmax(unsigned > MAX_STAMP_NS))
        raise ValueError(f'pose_stamp_ns[{index}] = {stamps[index]} ns is outside '
                         f'0..{MAX_STAMP_NS} ns (builtin_interfaces/Time, rclpy refuses '
                         'negative times)')
    return wide


def _float_rows(values, n: int, widths: Sequence[int], what: str) -> np.ndarray:
    """Return ``values`` as an (n, w) float64 array with w in ``widths``; ValueError if not."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f'{what} is not an array of numbers: {err}') from None
    if n == 0 and array.size == 0:
        return np.zeros((0, widths[-1]))
    if array.ndim != 2 or array.shape[0] != n or array.shape[1] not in widths:
        shapes = ' or '.join(f'({n}, {w})' for w in widths)
        raise ValueError(f'{what} must have shape {shapes} for {n} pose stamps, '
                         f'got {array.shape}')
    return array


def _encode(order: str, frame_id: str, stamp_ns: int, pose_stamp_ns, xyz, quat_xyzw,
            pose_frame_id: Optional[str]) -> bytes:
    """Return the CDR bytes of a Path in byte order ``order`` (see :func:`encode_path`)."""
    return _encode_many(order, frame_id, [stamp_ns], pose_stamp_ns, xyz, quat_xyzw, None,
                        pose_frame_id)[0]


def _encode_many(order: str, frame_id: str, stamps_ns: Sequence[int], pose_stamp_ns, xyz,
                 quat_xyzw, sizes: Optional[Sequence[int]],
                 pose_frame_id: Optional[str]) -> List[bytes]:
    """
    Return the CDR bytes of Paths of one frame id in byte order ``order`` (:func:`encode_paths`).

    ``sizes`` ``None``: one path of all the poses. Every path has the same
    header layout, so the poses of all of them are laid out in one array
    (:func:`_pose_words`) and each path's bytes are its header, its first
    pose and a slice of that array, joined in one copy.
    """
    header_name = _name_bytes(frame_id, 'frame_id')
    if pose_frame_id is not None and not isinstance(pose_frame_id, str):
        raise ValueError(f'pose_frame_id must be a str or None, got '
                         f'{type(pose_frame_id).__name__}')
    pose_name = _name_bytes(pose_frame_id or frame_id, 'pose_frame_id')
    heads = [_split_stamp(stamp, 'stamp_ns') for stamp in stamps_ns]
    stamps = _stamp_array(pose_stamp_ns)
    total = len(stamps)
    counts = [total] if sizes is None else [operator.index(n) for n in sizes]
    if len(counts) != len(heads) or min(counts, default=0) < 0 or sum(counts) != total:
        raise ValueError(f'sizes {counts} must be {len(heads)} counts >= 0 of the '
                         f'{total} pose stamps')
    xyz = _float_rows(xyz, total, (2, 3), 'xyz')
    quat = _float_rows(quat_xyzw, total, (4,), 'quat_xyzw')

    header_size = len(header_name) + 1
    count_offset = align(12 + header_size, 4)
    start = count_offset + 4
    name_size = len(pose_name) + 1
    prefix = _prefix_struct(order, header_size, count_offset)
    first = _first_pose_struct(order, name_size, start % 8)
    words = _pose_words(order, pose_name, stamps, xyz, quat)
    encapsulation = CDR_LE_HEADER if order == '<' else b'\x00\x00\x00\x00'
    out = []
    lo = 0
    for (sec, nanosec), n in zip(heads, counts):
        head = encapsulation + prefix.pack(sec, nanosec, header_size, header_name, n)
        if n:
            position = xyz[lo].tolist() + [0.0] * (3 - xyz.shape[1])
            head += first.pack(*divmod(int(stamps[lo]), NS_PER_S), name_size, pose_name,
                               *position, *quat[lo].tolist())
            out.append(b''.join((head, words[lo + 1:lo + n].data)))
        else:
            out.append(head)
        lo += n
    return out


def _pose_words(order: str, pose_name: bytes, stamps: np.ndarray, xyz: np.ndarray,
                quat: np.ndarray) -> np.ndarray:
    """
    Return the CDR of poses that start on a multiple of 8, as an (n, k) array of 8-byte words.

    Row ``i`` is the bytes of :func:`_pose_dtype`'s item for pose ``i`` (frame
    id ``pose_name``): word 0 its stamp (``sec``, ``nanosec``), then the frame
    id's length, bytes, NUL and zero padding (the same for every pose), then
    the seven float64. Plain columns of one array, not the fields of a
    structured one: several times faster to fill.
    """
    tag = _tag(order, pose_name)
    doubles = align(8 + len(tag), 8)
    words = np.empty((len(stamps), doubles // 8 + 7), dtype=order + 'u8')
    sec = stamps // NS_PER_S            # numpy divides by a scalar fast, divmod does not
    nanosec = stamps - sec * NS_PER_S
    if order == '<':
        words[:, 0] = sec | (nanosec << 32)
    else:
        words[:, 0] = (sec << 32) | nanosec
    words[:, 1:doubles // 8] = np.frombuffer(tag.ljust(doubles - 8, b'\x00'), order + 'u8')
    values = words.view(order + 'f8')[:, doubles // 8:]
    values[:, :xyz.shape[1]] = xyz
    values[:, xyz.shape[1]:3] = 0.0
    values[:, 3:] = quat
    return words


@functools.lru_cache(maxsize=256)
def _prefix_struct(order: str, header_size: int, count_offset: int) -> struct.Struct:
    """
    Return the struct of a Path's payload up to its first pose.

    Fields: the header's sec, nanosec, frame id length, the frame id (bytes
    and NUL; padded with zeros to ``count_offset``), the pose count.
    """
    return struct.Struct(f'{order}iII{header_size}s{count_offset - 12 - header_size}xI')


def encode_path(frame_id: str, stamp_ns: int, pose_stamp_ns, xyz, quat_xyzw,
                pose_frame_id: Optional[str] = None) -> bytes:
    """
    Return the CDR bytes (little endian, as ``serialize_message``) of a nav_msgs/Path.

    ``frame_id`` and ``stamp_ns`` [ns] go into the Path header; pose ``i``
    gets stamp ``pose_stamp_ns[i]`` [ns] (integers, (n,)), position
    ``xyz[i]`` [m] ((n, 3), or (n, 2) with z = 0) and orientation
    ``quat_xyzw[i]`` ((n, 4), see :func:`yaw_quaternions`), and header frame
    ``pose_frame_id or frame_id``. Stamps must lie in 0..MAX_STAMP_NS.
    Raises ValueError for inputs that do not fit a Path (shapes, stamps,
    frame ids that are not str or hold a NUL).
    """
    return _encode('<', frame_id, stamp_ns, pose_stamp_ns, xyz, quat_xyzw, pose_frame_id)


def encode_paths(frame_id: str, stamps_ns: Sequence[int], pose_stamp_ns, xyz, quat_xyzw,
                 sizes: Sequence[int], pose_frame_id: Optional[str] = None) -> List[bytes]:
    """
    Return the CDR bytes of several nav_msgs/Paths of one frame id, as :func:`encode_path` each.

    Path ``i`` has header stamp ``stamps_ns[i]`` [ns] and the next
    ``sizes[i]`` poses of ``pose_stamp_ns``, ``xyz`` and ``quat_xyzw`` (the
    poses of every path one after the other). The bytes are those of
    :func:`encode_path` on each path's slice, bit for bit, in a few numpy
    operations for all the paths together (the replanner's 64 drones).
    Raises ValueError like :func:`encode_path`, and for ``sizes`` that do
    not split the poses.
    """
    return _encode_many('<', frame_id, stamps_ns, pose_stamp_ns, xyz, quat_xyzw, sizes,
                        pose_frame_id)


# ------------------------------------------------------------------------- decode


def _text(raw: bytes, what: str) -> str:
    """Return a frame id's bytes as text; raise ValueError for NUL bytes or bad UTF-8."""
    if b'\x00' in raw:
        raise ValueError(f'Path CDR: {what} {raw!r} contains a NUL byte')
    try:
        return raw.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ValueError(f'Path CDR: {what} {raw!r} is not valid UTF-8: {err}') from None


def _stamp_ns(sec: int, nanosec: int, what: str) -> int:
    """Return a Time as nanoseconds [ns]; raise ValueError for negative or unnormalised ones."""
    if sec < 0 or nanosec >= NS_PER_S:
        raise ValueError(f'Path CDR: {what} (sec={sec}, nanosec={nanosec}) is not a valid '
                         'time (sec >= 0 and nanosec < 10**9 required)')
    return sec * NS_PER_S + nanosec


def _stamps_ns(sec: np.ndarray, nanosec: np.ndarray, first: int = 0) -> np.ndarray:
    """Return stamps [ns] (int64) of poses ``first``.. from their fields; ValueError if bad."""
    stamps = np.multiply(sec, NS_PER_S, dtype=np.int64)
    if len(sec) and (sec.min() < 0 or nanosec.max() >= NS_PER_S):
        i = int(np.argmax((sec < 0) | (nanosec >= NS_PER_S)))
        _stamp_ns(int(sec[i]), int(nanosec[i]), f'poses[{first + i}].header.stamp')
    return np.add(stamps, nanosec, out=stamps)


#: ``(pose stamps [ns] (n,) int64, the poses' seven doubles (n, 7), pose frame ids or None)``.
Decoded = Tuple[np.ndarray, np.ndarray, Optional[tuple]]


def _uniform(payload: CdrPayload, start: int, n: int, name_size: int,
             header_name: bytes) -> Optional[Decoded]:
    """
    Read ``n >= 1`` poses whose frame ids are all ``name_size`` long, vectorised.

    Returns ``(pose stamps [ns], doubles, pose frame ids or None)``, the
    doubles a read-only (n, 7) view of the bytes (each pose's doubles are
    ``itemsize`` after the previous ones, the first pose's included), or
    ``None`` when the poses do not have that layout (then the general reader
    decides).
    """
    if name_size < 1 or start + 12 + name_size + _POSE_BYTES > payload.size:
        return None
    first = _first_pose_struct(payload.order, name_size, start % 8)
    rest = _pose_dtype(payload.order, name_size)
    if start + first.size + (n - 1) * rest.itemsize != payload.size:
        return None
    sec, nanosec, _, raw = first.unpack_from(payload.data, start)[:4]
    if raw[-1] != 0:
        return None
    records = np.frombuffer(payload.data, rest, n - 1, start + first.size)
    same = records['tag'].tobytes() == _tag(payload.order, raw[:-1]) * (n - 1)
    if not same and not (np.all(records['size'] == name_size)
                         and np.all(records['nul'] == 0)):
        return None
    stamps = np.empty(n, dtype=np.int64)
    stamps[0] = _stamp_ns(sec, nanosec, 'poses[0].header.stamp')
    stamps[1:] = _stamps_ns(records['sec'], records['nanosec'], 1)
    doubles = np.ndarray((n, 7), payload.order + 'f8', payload.data,
                         start + first.size - _POSE_BYTES, (rest.itemsize, 8))
    if same:
        name = raw[:-1]
        pose_frame_ids = None if name == header_name else (
            (_text(name, 'poses[0].header.frame_id'),) * n)
    else:
        names = np.zeros((n, name_size - 1), dtype=np.uint8)
        names[0] = np.frombuffer(raw[:-1], dtype=np.uint8)
        if name_size > 1:
            names[1:] = records['name']
        pose_frame_ids = _pose_names(names)
    return stamps, doubles, pose_frame_ids


def _pose_names(names: np.ndarray) -> tuple:
    """Return the frame ids of an (n, k) uint8 array of frame id bytes (k > 0)."""
    n, k = names.shape
    if not names.all():
        i = int(np.argmax(~names.all(axis=1)))
        _text(names[i].tobytes(), f'poses[{i}].header.frame_id')
    unique, inverse = np.unique(np.ascontiguousarray(names).view(f'S{k}')[:, 0],
                                return_inverse=True)
    texts = [_text(raw, 'a pose frame_id') for raw in unique.tolist()]
    return tuple(texts[i] for i in inverse.reshape(-1).tolist())


def _general(payload: CdrPayload, start: int, n: int, frame_id: str) -> Decoded:
    """Read ``n`` poses of any frame ids, one by one; ValueError naming what is wrong."""
    sec = np.empty(n, dtype=np.int64)
    nanosec = np.empty(n, dtype=np.int64)
    double_offsets = np.empty(n, dtype=np.int64)
    names = []
    cache = {}
    offset = start
    for i in range(n):
        offset = align(offset, 4)
        sec[i], nanosec[i], size = payload.uints(offset, 'iII', f'poses[{i}].header')
        raw = payload.name(offset + 12, size, f'poses[{i}].header.frame_id')
        if raw not in cache:
            cache[raw] = _text(raw, f'poses[{i}].header.frame_id')
        names.append(cache[raw])
        offset = align(offset + 12 + size, 8)
        payload.need(offset, _POSE_BYTES, f'poses[{i}].pose')
        double_offsets[i] = offset
        offset += _POSE_BYTES
    if offset != payload.size:
        raise ValueError(f'Path CDR: {payload.size - offset} bytes after the last pose')
    data = np.frombuffer(payload.data, dtype=np.uint8)
    gathered = data[double_offsets[:, None] + np.arange(_POSE_BYTES)]
    doubles = gathered.view(payload.order + 'f8').reshape(n, 7)
    pose_frame_ids = None if all(name == frame_id for name in names) else tuple(names)
    return _stamps_ns(sec, nanosec), doubles, pose_frame_ids


def decode_path_doubles(data) -> Tuple[str, int, np.ndarray, np.ndarray, Optional[tuple]]:
    """
    Return ``(frame_id, stamp_ns, pose_stamp_ns, doubles, pose_frame_ids)`` of a Path's CDR.

    The fields of :func:`decode_path`, with the same checks, but the poses
    as one (n, 7) float64 array (position x, y, z, orientation x, y, z, w),
    which may be a read-only, strided view of ``data`` in its byte order:
    for a reader that copies out only what it needs.
    """
    payload = payload_of(data, 'Path')
    sec, nanosec, header_size = payload.uints(0, 'iII', 'header')
    header_name = payload.name(12, header_size, 'header.frame_id')
    frame_id = _text(header_name, 'header.frame_id')
    stamp_ns = _stamp_ns(sec, nanosec, 'header.stamp')
    count_offset = align(12 + header_size, 4)
    (n,) = payload.uints(count_offset, 'I', 'poses count')
    start = count_offset + 4
    if n * _MIN_POSE_BYTES > payload.size - start:
        raise ValueError(f'Path CDR: {n} poses need at least {n * _MIN_POSE_BYTES} bytes, '
                         f'only {payload.size - start} follow the count')
    if n == 0:
        if start != payload.size:
            raise ValueError(f'Path CDR: {payload.size - start} bytes after the last pose')
        return frame_id, stamp_ns, np.zeros(0, np.int64), np.zeros((0, 7)), None
    (name_size,) = payload.uints(start + 8, 'I', 'poses[0].header')
    decoded = _uniform(payload, start, n, name_size, header_name)
    if decoded is None:
        decoded = _general(payload, start, n, frame_id)
    return (frame_id, stamp_ns, *decoded)


def decode_path(data) -> PathArrays:
    """
    Return the arrays of a nav_msgs/Path from its CDR bytes (``bytes``, ``bytearray``, ...).

    Reads what ``serialize_message`` writes (and big-endian CDR). Poses whose
    frame ids all have the same length are read in one vectorised step; any
    other path pose by pose. Raises ValueError, saying what is wrong, for
    bytes that are not a complete Path (truncated, garbage, trailing bytes,
    invalid stamps or frame ids; see the module docstring); TypeError for an
    object that is not bytes-like.
    """
    frame_id, stamp_ns, stamps, doubles, pose_frame_ids = decode_path_doubles(data)
    return PathArrays(frame_id, stamp_ns, stamps,
                      np.array(doubles[:, :3], dtype=np.float64, order='C'),
                      np.array(doubles[:, 3:], dtype=np.float64, order='C'), pose_frame_ids)
