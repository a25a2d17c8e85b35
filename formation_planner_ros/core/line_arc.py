"""
Line-arc paths: the node polyline with its corners rounded by circular arcs.

A drone cannot fly a polyline's corner: at every interior node the path
leaves the incoming segment ``d = R tan(theta / 2)`` before the node, turns
on a circle of radius ``R`` (``theta`` the heading change), and joins the
outgoing segment ``d`` after it. A drone already flying (a replan mid-flight)
starts along its heading: the path first turns on a circle tangent to it,
then flies the tangent from that circle to the next node.

The path is parameterised by its exact arc length ``p`` [m], so its tangent
is a unit vector and the curvature is 0 on lines and ``+-1/R`` on arcs: a
drone flying it at speed ``v = p'`` accelerates by ``p''`` along the path
and ``v^2 / R`` across it, exactly. Clearances to circles and the area
bounds are computed in closed form, not sampled. Lengths [m], angles [rad].
"""

from dataclasses import dataclass, field
import functools
import math
from typing import Optional, Sequence, Tuple, Union

from formation_planner_ros.core.model import Bounds
import numpy as np

_EPS = 1e-9
#: Smallest corner radius [m] where the segments leave room for it (where they leave
#: less, a corner gets all of it: a U-turn after a short segment); never a kink.
MIN_RADIUS_M = 0.5
#: From this many points on, :meth:`LineArcPath.frame` looks the sines and cosines
#: of the lines' headings up instead of computing them (fewer: computing is cheaper).
_LOOKUP_MIN_POINTS = 768


def _wrap(a):
    """Return angles [rad] wrapped into ``[-pi, pi)``."""
    return (np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, eq=False)
class LineArcPath:
    """
    A G1 path of line and arc pieces, parameterised by arc length ``p`` [m].

    Per piece: start parameter ``p0`` [m], ``length`` [m], start point
    ``xy0`` [m] (k, 2), start heading ``heading0`` [rad] and curvature
    ``curvature`` [1/m] (0 for a line, ``+1/R`` turning left, ``-1/R``
    right). ``nodes`` are the polyline it rounds (for plots and reports) and
    ``corner`` the node each arc rounds (0 for the first turn from the
    start heading, -1 for a line).
    """

    p0: np.ndarray
    length: np.ndarray
    xy0: np.ndarray
    heading0: np.ndarray
    curvature: np.ndarray
    nodes: np.ndarray
    corner: np.ndarray
    #: Per piece: sine and cosine of the start heading, whether it turns, its
    #: curvature where it turns (1 on lines) and the start point's x and y [m]:
    #: looked up, not computed per point.
    _sin0: np.ndarray = field(init=False, repr=False, compare=False)
    _cos0: np.ndarray = field(init=False, repr=False, compare=False)
    _turning: np.ndarray = field(init=False, repr=False, compare=False)
    _safe_curvature: np.ndarray = field(init=False, repr=False, compare=False)
    _x0: np.ndarray = field(init=False, repr=False, compare=False)
    _y0: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Tabulate what every evaluation needs per piece."""
        heading0 = np.asarray(self.heading0, dtype=float)
        turning = np.abs(self.curvature) > _EPS
        object.__setattr__(self, '_sin0', np.sin(heading0))
        object.__setattr__(self, '_cos0', np.cos(heading0))
        object.__setattr__(self, '_turning', turning)
        object.__setattr__(self, '_safe_curvature', np.where(turning, self.curvature, 1.0))
        xy0 = np.asarray(self.xy0, dtype=float).reshape(-1, 2)
        object.__setattr__(self, '_x0', np.ascontiguousarray(xy0[:, 0]))
        object.__setattr__(self, '_y0', np.ascontiguousarray(xy0[:, 1]))

    @functools.cached_property
    def pieces_table(self) -> np.ndarray:
        """
        Return the (9, k) table of the pieces, one column gathered per point when sampling many.

        Rows: ``p0`` [m], ``curvature`` [1/m], turning (1.0 or 0.0), the
        curvature where it turns (1 on lines) [1/m], ``heading0`` [rad], its
        sine and cosine, ``xy0`` [m] (two rows). Built on first use.
        """
        return np.array([self.p0, self.curvature, self._turning, self._safe_curvature,
                         self.heading0, self._sin0, self._cos0, self._x0, self._y0],
                        dtype=float)

    @property
    def total_length(self) -> float:
        """Return the path's length [m]."""
        return float(self.p0[-1] + self.length[-1]) if len(self.p0) else 0.0

    @property
    def breaks(self) -> np.ndarray:
        """Return the parameters [m] where pieces meet, 0 and the end included."""
        return np.append(self.p0, self.total_length)

    @property
    def start_xy(self) -> np.ndarray:
        """Return the first point [m]."""
        return np.asarray(self.nodes[0], dtype=float)

    @property
    def end_xy(self) -> np.ndarray:
        """Return the last point [m]."""
        return np.asarray(self.nodes[-1], dtype=float)

    def _piece(self, p) -> Tuple[np.ndarray, np.ndarray]:
        # np.minimum/np.maximum: np.clip costs a few microseconds more per call
        p = np.minimum(np.maximum(np.asarray(p, dtype=float), 0.0), self.total_length)
        k = np.minimum(np.maximum(np.searchsorted(self.p0, p, side='right') - 1, 0),
                       len(self.p0) - 1)
        return k, p - self.p0[k]

    def heading(self, p) -> np.ndarray:
        """Return the direction of travel [rad] at parameters ``p`` [m]."""
        k, s = self._piece(p)
        return self.heading0[k] + self.curvature[k] * s

    def __call__(self, p) -> np.ndarray:
        """Return positions [m] at parameters ``p`` [m], shape ``p.shape + (2,)``."""
        return self.frame(p)[0]

    def frame(self, p) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return positions [m], unit tangents and signed curvatures [1/m] at ``p`` [m]."""
        k, s = self._piece(p)
        kap = self.curvature[k]
        turning = self._turning[k]
        safe = self._safe_curvature[k]
        heading0 = self.heading0[k]
        h1 = heading0 + kap * s
        sin0, cos0 = self._sin0[k], self._cos0[k]
        if h1.size < _LOOKUP_MIN_POINTS:
            sin1, cos1 = np.sin(h1), np.cos(h1)
        else:
            # where h1 is heading0 bit for bit (lines; not +-0.0, whose sum may flip the
            # sign), its sine and cosine are the piece's: only the others are computed
            sin1, cos1 = sin0.copy(), cos0.copy()
            bends = np.flatnonzero((h1 != heading0) | (heading0 == 0.0))
            sin1[bends] = np.sin(h1[bends])
            cos1[bends] = np.cos(h1[bends])
        dx = np.where(turning, (sin1 - sin0) / safe, s * cos0)
        dy = np.where(turning, (cos0 - cos1) / safe, s * sin0)
        out = np.empty(np.shape(s) + (2,))
        np.add(self._x0[k], dx, out=out[..., 0])
        np.add(self._y0[k], dy, out=out[..., 1])
        return out, np.stack([cos1, sin1], axis=-1), kap

    def tangent(self, p) -> np.ndarray:
        """Return the unit tangents at parameters ``p`` [m]."""
        h = self.heading(p)
        return np.stack([np.cos(h), np.sin(h)], axis=-1)

    def curvature_at(self, p) -> np.ndarray:
        """Return the signed curvature [1/m] at parameters ``p`` [m]."""
        k, _ = self._piece(p)
        return self.curvature[k]

    # ----------------------------------------------------------------- clearance

    def piece_clearance(self, circles: np.ndarray) -> np.ndarray:
        """
        Return the exact least distance [m] of every piece from every circle's edge.

        ``circles`` is ``(c, 3)`` ``[cx, cy, r]``; the result ``(pieces, c)``
        is negative where a piece enters a circle.
        """
        n = len(self.p0)
        if n == 0 or len(circles) == 0:
            return np.full((n, len(circles)), np.inf)
        centres = np.asarray(circles[:, :2], dtype=float)
        radius = np.asarray(circles[:, 2], dtype=float)
        start = self.xy0
        end = self(self.p0 + self.length)
        out = np.empty((n, len(circles)))
        line = np.abs(self.curvature) <= _EPS
        if line.any():
            a, b = start[line], end[line]
            ab = b - a
            denom = np.maximum(np.einsum('ij,ij->i', ab, ab), 1e-300)
            rel = centres[None, :, :] - a[:, None, :]
            s = np.clip(np.einsum('ijk,ik->ij', rel, ab) / denom[:, None], 0.0, 1.0)
            closest = a[:, None, :] + s[..., None] * ab[:, None, :]
            out[line] = np.hypot(*(closest - centres[None]).transpose(2, 0, 1)) - radius
        arc = ~line
        if arc.any():
            kap = self.curvature[arc]
            big_r = 1.0 / np.abs(kap)
            h0 = self.heading0[arc]
            sign = np.sign(kap)
            # centre of the turn: to the left (kap > 0) or right of the start heading
            o = start[arc] + (big_r * sign)[:, None] * np.stack([-np.sin(h0), np.cos(h0)], 1)
            a0 = np.arctan2(start[arc, 1] - o[:, 1], start[arc, 0] - o[:, 0])
            sweep = self.length[arc] * kap                        # signed angle swept
            rel = centres[None, :, :] - o[:, None, :]
            dist_o = np.hypot(rel[..., 0], rel[..., 1])
            ang = np.arctan2(rel[..., 1], rel[..., 0])
            along = _wrap((ang - a0[:, None]) * sign[:, None])    # angle from start, turn sense
            along = np.where(along < 0.0, along + 2.0 * math.pi, along)
            within = along <= np.abs(sweep)[:, None] + 1e-12
            to_arc = np.abs(dist_o - big_r[:, None])
            ends = np.minimum(
                np.hypot(*(centres[None] - start[arc][:, None]).transpose(2, 0, 1)),
                np.hypot(*(centres[None] - end[arc][:, None]).transpose(2, 0, 1)))
            out[arc] = np.where(within, to_arc, ends) - radius
        return out

    def clearance(self, circles: np.ndarray) -> float:
        """Return the exact least distance [m] of the path from any circle's edge."""
        if len(circles) == 0:
            return math.inf
        return float(self.piece_clearance(circles).min())

    def extent(self) -> Tuple[float, float, float, float]:
        """Return the exact bounding box ``(x_min, y_min, x_max, y_max)`` [m]."""
        pts = [self.xy0, self(self.p0 + self.length)]
        arc = np.abs(self.curvature) > _EPS
        for k in np.nonzero(arc)[0]:
            kap = self.curvature[k]
            big_r = 1.0 / abs(kap)
            h0 = self.heading0[k]
            normal = np.array([-math.sin(h0), math.cos(h0)])
            o = self.xy0[k] + big_r * math.copysign(1.0, kap) * normal
            a0 = math.atan2(self.xy0[k, 1] - o[1], self.xy0[k, 0] - o[0])
            sweep = self.length[k] * kap
            for axis_angle in (0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi):
                along = float(_wrap((axis_angle - a0) * math.copysign(1.0, kap)))
                if along < 0.0:
                    along += 2.0 * math.pi
                if along <= abs(sweep):
                    pts.append((o + big_r * np.array([math.cos(axis_angle),
                                                      math.sin(axis_angle)]))[None])
        allpts = np.vstack(pts)
        return (float(allpts[:, 0].min()), float(allpts[:, 1].min()),
                float(allpts[:, 0].max()), float(allpts[:, 1].max()))

    def inside(self, bounds: Bounds, margin: float = 0.0) -> bool:
        """Return True when the whole path lies within ``bounds``, ``margin`` [m] inside."""
        x0, y0, x1, y1 = self.extent()
        return (x0 >= bounds.x_min + margin - 1e-9 and y0 >= bounds.y_min + margin - 1e-9
                and x1 <= bounds.x_max - margin + 1e-9 and y1 <= bounds.y_max - margin + 1e-9)

    def arc_radii(self) -> np.ndarray:
        """Return the radius [m] of every arc piece (for reports)."""
        kap = self.curvature[np.abs(self.curvature) > _EPS]
        return 1.0 / np.abs(kap)


# ----------------------------------------------------------------- construction


class PathError(ValueError):
    """A polyline that cannot be rounded into a flyable path (the reason says why)."""


def _tangent_from_circle(o: np.ndarray, radius: float, sign: float,
                         target: np.ndarray) -> Optional[Tuple[float, np.ndarray]]:
    """
    Return ``(swept angle [rad] >= 0, tangent point)`` leaving the circle towards ``target``.

    The drone circles ``o`` with ``radius`` counter-clockwise (``sign`` +1)
    or clockwise (-1), starting from the angle of the start point (given
    implicitly by the caller); ``None`` when ``target`` lies inside the circle.
    """
    rel = target - o
    dist = math.hypot(rel[0], rel[1])
    if dist <= radius * (1.0 + 1e-9):
        return None
    beta = math.atan2(rel[1], rel[0])
    alpha = math.acos(radius / dist)
    # The tangent point angle: turning left the drone leaves at beta - alpha.
    leave = beta - sign * alpha
    point = o + radius * np.array([math.cos(leave), math.sin(leave)])
    return leave, point


def line_arc_path(nodes: np.ndarray, radii: Union[Sequence[float], np.ndarray],
                  start_heading: Optional[float] = None,
                  start_radius: float = 0.0) -> LineArcPath:
    """
    Return the line-arc path through the polyline ``nodes`` (k, 2) [m].

    ``radii`` [m] has one wished corner radius per node (ends ignored); a
    corner gets at most the radius its segments leave room for (each segment
    lends at most half of its length to each of its corners, all of it at
    the ends). ``start_heading`` [rad] is the drone's direction of flight
    and ``start_radius`` [m] the radius of the first turn onto the first
    segment (its least radius at its current speed). Raises
    :class:`PathError` when the first node lies inside that turn's circle.
    """
    nodes = np.asarray(nodes, dtype=float)
    keep = [0]
    for k in range(1, len(nodes)):
        if math.hypot(*(nodes[k] - nodes[keep[-1]])) > 1e-6:
            keep.append(k)
    if len(keep) > 1 and keep[-1] != len(nodes) - 1:
        keep[-1] = len(nodes) - 1
    pts = nodes[keep]
    wished = np.asarray(radii, dtype=float)[keep] if len(radii) == len(nodes) else \
        np.zeros(len(pts))
    pieces = []   # (xy0, heading0, curvature, length, corner)
    if len(pts) < 2:
        return _assemble([], nodes)
    cursor = pts[0]
    heading = math.atan2(*(pts[1] - pts[0])[::-1])
    if start_heading is not None and start_radius > 0.0:
        turn = float(_wrap(heading - start_heading))
        if abs(turn) > 1e-9:
            best = None
            for sign in ((1.0, -1.0) if turn > 0 else (-1.0, 1.0)):
                normal = np.array([-math.sin(start_heading), math.cos(start_heading)])
                o = pts[0] + sign * start_radius * normal
                found = _tangent_from_circle(o, start_radius, sign, pts[1])
                if found is None:
                    continue
                leave, point = found
                a0 = math.atan2(pts[0][1] - o[1], pts[0][0] - o[0])
                swept = float(_wrap((leave - a0) * sign))
                if swept < 0.0:
                    swept += 2.0 * math.pi
                best = (sign, swept, point)
                break
            if best is None:
                raise PathError(f'the first node is inside the turning circle of radius '
                                f'{start_radius:.1f} m')
            sign, swept, point = best
            pieces.append((cursor, start_heading, sign / start_radius, swept * start_radius, 0))
            cursor = point
            heading = start_heading + sign * swept
    # Corners: nodes 1 .. n-2 with the incoming direction from the cursor.
    seg_in_start = cursor
    for k in range(1, len(pts) - 1):
        d_in = pts[k] - seg_in_start
        len_in = math.hypot(d_in[0], d_in[1])
        d_out = pts[k + 1] - pts[k]
        len_out = math.hypot(d_out[0], d_out[1])
        h_in = math.atan2(d_in[1], d_in[0]) if len_in > 1e-9 else heading
        h_out = math.atan2(d_out[1], d_out[0])
        theta = float(_wrap(h_out - h_in))
        if abs(theta) < 1e-9 or len_in <= 1e-9:
            pieces.append((seg_in_start, h_in, 0.0, len_in, -1))
            seg_in_start = pts[k]
            continue
        # the first segment of a drone already flying keeps half its length straight,
        # to brake for this corner
        room_in = len_in if k == 1 and start_radius <= 0.0 else 0.5 * len_in
        room_out = len_out if k == len(pts) - 2 else 0.5 * len_out
        tan_half = math.tan(0.5 * abs(theta))
        room = min(room_in, room_out) / tan_half
        radius = max(min(float(wished[k]), room), min(MIN_RADIUS_M, room))
        d = radius * tan_half
        arc_start = pts[k] - d * d_in / len_in
        pieces.append((seg_in_start, h_in, 0.0, max(0.0, len_in - d), -1))
        sign = math.copysign(1.0, theta)
        pieces.append((arc_start, h_in, sign / radius, abs(theta) * radius, keep[k]))
        seg_in_start = pts[k] + d * d_out / len_out
    d_last = pts[-1] - seg_in_start
    pieces.append((seg_in_start, math.atan2(d_last[1], d_last[0]), 0.0,
                   math.hypot(d_last[0], d_last[1]), -1))
    return _assemble([pc for pc in pieces if pc[3] > 1e-9], pts)


def _assemble(pieces, nodes: np.ndarray) -> LineArcPath:
    if not pieces:
        nodes = np.asarray(nodes, dtype=float)
        return LineArcPath(np.zeros(1), np.zeros(1), nodes[:1].copy(),
                           np.zeros(1), np.zeros(1), nodes[[0, -1]], np.full(1, -1))
    xy0 = np.array([pc[0] for pc in pieces], dtype=float)
    heading0 = np.array([pc[1] for pc in pieces], dtype=float)
    curvature = np.array([pc[2] for pc in pieces], dtype=float)
    length = np.array([pc[3] for pc in pieces], dtype=float)
    corner = np.array([pc[4] for pc in pieces], dtype=int)
    p0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    return LineArcPath(p0, length, xy0, heading0, curvature, np.asarray(nodes, dtype=float),
                       corner)
