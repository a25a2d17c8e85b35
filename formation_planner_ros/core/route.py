"""
Global route among circular strike zones: a tangent visibility graph.

The shortest path from a start to a goal that stays outside a set of disks
(and inside an axis-aligned rectangle) is made of straight segments tangent
to the circles and of arcs along them; it never bends anywhere else (the
rectangle is convex, so its walls add no vertices). This module builds the
graph of those pieces once per set of circles and answers start/goal
queries with Dijkstra.

The graph is directed: a node is a tangent point together with the sense of
travel around its circle (counter-clockwise or clockwise). A segment leaves
and enters a node with the sense it is tangent to, and an arc keeps its
sense, so every route is G1 (tangent-continuous) by construction.

Lengths are in metres [m], angles in radians [rad], counter-clockwise from
+x.
"""

from dataclasses import dataclass
import math
from typing import Any, List, Optional, Tuple, Union

from formation_planner_ros.core.memo import Memo
from formation_planner_ros.core.model import Bounds
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

TWO_PI = 2.0 * np.pi
REL_TOL = 1e-9
"""Relative tolerance of the segment/circle and bounds tests."""
ANG_TOL = 1e-9
"""Angular tolerance of the arc/blocked-interval tests [rad]."""
SHRINK_REL = 1e-6
"""A circle holding the start or goal is shrunk to this far below it (relative)."""

CCW = 0
CW = 1
#: Tangent graphs kept by :func:`shared_graph` (the attempts of a replan, and the
#: replans of one threat set, route around the same circles).
GRAPH_CACHE_SIZE = 16
#: the search looks first only at tangent points through which a route is at most
#: these many times the straight distance, then the whole graph (exact at every step)
SEARCH_BOUND_FACTORS = (1.05, 1.25)


@dataclass(frozen=True, eq=False)
class Route:
    """
    Shortest safe route from start to goal.

    Attributes
    ----------
    points:
        ``(k, 2)`` polyline [m] from start to goal: tangent points, and arcs
        sampled so that consecutive points subtend at most ``arc_step_rad``.
    s:
        ``(k,)`` exact arc length along the route at each point [m]
        (``s[0] = 0``, ``s[-1] = length_m``).
    length_m:
        Exact length: straight tangent segments plus circular arcs [m].
    pieces:
        ``(k - 1, 5)`` exact curve between consecutive points: ``[cx, cy, r,
        theta0, dtheta]`` ([m], [m], [m], [rad], [rad]) for an arc, ``r = 0``
        for a straight piece.

    """

    points: np.ndarray
    s: np.ndarray
    length_m: float
    pieces: Optional[np.ndarray] = None

    def point_at(self, s: float) -> np.ndarray:
        """Return the point [m] at arc length ``s`` [m] (clamped to the route)."""
        s = float(np.clip(s, 0.0, self.length_m))
        if len(self.points) < 2:
            return self.points[0].copy()
        k = int(np.clip(np.searchsorted(self.s, s, side='right') - 1, 0, len(self.s) - 2))
        ds = self.s[k + 1] - self.s[k]
        f = 0.0 if ds <= 0.0 else (s - self.s[k]) / ds
        if self.pieces is not None and self.pieces[k, 2] > 0.0:
            cx, cy, r, theta0, dtheta = self.pieces[k]
            theta = theta0 + f * dtheta
            return np.array([cx + r * np.cos(theta), cy + r * np.sin(theta)])
        return self.points[k] + f * (self.points[k + 1] - self.points[k])


def _unit(theta: np.ndarray) -> np.ndarray:
    """Return unit vectors ``(..., 2)`` at angles ``theta`` [rad]."""
    return np.stack((np.cos(theta), np.sin(theta)), axis=-1)


def segments_clear(a: np.ndarray, b: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """
    Return ``(m,)`` True where segment ``a[i] -> b[i]`` enters no circle.

    ``a``, ``b`` are ``(m, 2)`` [m], ``circles`` is ``(k, 3)`` ``[cx, cy, r]``.
    A segment touching a circle (tangent, or ending on it) is clear; the
    tolerance is ``REL_TOL`` of the radius.
    """
    m = len(a)
    if m == 0 or len(circles) == 0:
        return np.ones(m, dtype=bool)
    abx = (b[:, 0] - a[:, 0])[:, None]
    aby = (b[:, 1] - a[:, 1])[:, None]
    acx = circles[None, :, 0] - a[:, 0, None]
    acy = circles[None, :, 1] - a[:, 1, None]
    ab2 = abx * abx + aby * aby
    t = (acx * abx + acy * aby) / np.where(ab2 > 0.0, ab2, 1.0)
    np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
    dx = acx - t * abx
    dy = acy - t * aby
    limit = (circles[:, 2] * (1.0 - REL_TOL)) ** 2
    return ~((dx * dx + dy * dy) < limit[None, :]).any(axis=1)


def _inside_bounds(points: np.ndarray, bounds: Optional[Bounds], tol: float) -> np.ndarray:
    """Return ``(m,)`` True where ``points`` ``(m, 2)`` lie in ``bounds`` (+ ``tol`` [m])."""
    if bounds is None:
        return np.ones(len(points), dtype=bool)
    x = points[:, 0]
    y = points[:, 1]
    return ((x >= bounds.x_min - tol) & (x <= bounds.x_max + tol)
            & (y >= bounds.y_min - tol) & (y <= bounds.y_max + tol))


_WALL_IS_MIN = np.array([True, False, True, False])
_WALL_OFFSET = np.array([0.0, 0.0, 0.5 * np.pi, 0.5 * np.pi])


def _drop_nested(circles: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """
    Return the indices of circles not contained in another one (one of equal copies).

    ``dist`` is the ``(k, k)`` matrix of centre distances [m].
    """
    k = len(circles)
    if k < 2:
        return np.arange(k)
    r = circles[:, 2]
    tol = REL_TOL * np.maximum(r[:, None], r[None, :])
    # inside[i, j]: circle i lies in circle j.
    inside = dist + r[:, None] <= r[None, :] + tol
    # Of two equal circles, the lower index survives.
    inside &= ~(inside.T & np.tri(k, k, -1, dtype=bool).T)
    np.fill_diagonal(inside, False)
    return np.flatnonzero(~inside.any(axis=1))


def _blocked_intervals(circles: np.ndarray, delta: np.ndarray, dist: np.ndarray,
                       bounds: Optional[Bounds]) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the arcs of each circle inside other circles or outside the walls.

    ``delta`` ``(k, k, 2)`` holds ``centre_j - centre_i`` [m] and ``dist``
    its norms. The result is the ``(starts, ends)`` of :func:`_union_keys`.
    """
    k = len(circles)
    r = circles[:, 2]
    ri = r[:, None]
    rj = r[None, :]
    overlap = (dist < ri + rj) & (dist > np.abs(ri - rj))
    np.fill_diagonal(overlap, False)
    cos_b = (ri * ri + dist * dist - rj * rj) / np.where(overlap, 2.0 * ri * dist, 1.0)
    half = np.arccos(np.minimum(np.maximum(cos_b, -1.0), 1.0))
    start = np.arctan2(delta[..., 1], delta[..., 0]) - half
    length = np.where(overlap, 2.0 * half, -1.0)
    if bounds is not None:
        # Blocked where cos(theta - offset) < lim (walls x_min, y_min) or > lim
        # (x_max, y_max), lim = (wall - centre) / r.
        lim = np.empty((k, 4))
        lim[:, 0] = bounds.x_min - circles[:, 0]
        lim[:, 1] = bounds.x_max - circles[:, 0]
        lim[:, 2] = bounds.y_min - circles[:, 1]
        lim[:, 3] = bounds.y_max - circles[:, 1]
        lim /= ri
        acos = np.arccos(np.minimum(np.maximum(lim, -1.0), 1.0))
        w_start = _WALL_OFFSET + np.where(_WALL_IS_MIN, acos, -acos)
        w_len = np.where(_WALL_IS_MIN, TWO_PI - 2.0 * acos, 2.0 * acos)
        full = np.where(_WALL_IS_MIN, lim >= 1.0, lim <= -1.0)
        w_len[full] = 2.0 * TWO_PI
        start = np.concatenate((start, w_start), axis=1)
        length = np.concatenate((length, w_len), axis=1)
    circle, col = np.nonzero(length > 2.0 * ANG_TOL)
    return _union_keys(circle, np.mod(start[circle, col], TWO_PI), length[circle, col])


KEY_STRIDE = 16.0
"""Angle keys are ``circle * KEY_STRIDE + angle`` [rad], so circles never mix (> 4 pi)."""


def _union_keys(circle: np.ndarray, start: np.ndarray,
                length: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the blocked arcs as sorted disjoint key intervals ``(starts, ends)``.

    Arcs ``start`` in [0, 2 pi), ``length`` [rad] on circle ``circle`` are
    unrolled onto [0, 4 pi] (each also shifted by -2 pi and +2 pi, clipped),
    so an arc of a query starting in [0, 2 pi) never needs to wrap; then
    merged per circle.
    """
    full = length >= TWO_PI
    start = np.where(full, -TWO_PI, start)
    end = np.where(full, 2.0 * TWO_PI, start + length)
    base = np.tile(circle * KEY_STRIDE, 3)
    shift = np.repeat([-TWO_PI, 0.0, TWO_PI], len(circle))
    lo = np.tile(start, 3) + shift
    hi = np.tile(end, 3) + shift
    keep = (hi > 0.0) & (lo < 2.0 * TWO_PI)
    lo = base[keep] + np.maximum(lo[keep], 0.0)
    hi = base[keep] + np.minimum(hi[keep], 2.0 * TWO_PI)
    if len(lo) == 0:
        return lo, hi
    order = np.argsort(lo, kind='stable')
    lo, hi = lo[order], hi[order]
    reach = np.maximum.accumulate(hi)
    first = np.concatenate(([True], lo[1:] > reach[:-1]))
    group = np.cumsum(first) - 1
    ends = np.zeros(int(group[-1]) + 1)
    np.maximum.at(ends, group, hi)
    return lo[first], ends


class TangentGraph:
    """
    Tangent visibility graph of a set of circles, built once per threat set.

    Parameters
    ----------
    circles:
        ``(k, 3)`` ``[cx, cy, r]`` [m], already inflated by the caller's
        route margin.
    bounds:
        Flight area the route must stay in, ``None`` for none.
    hard_radii:
        ``(k,)`` radii [m] the route must never go inside (real radius plus
        planner margin); defaults to ``circles[:, 2]``. A start or goal
        between the hard and the inflated radius shrinks that circle for
        the query.
    arc_step_rad:
        Largest angle [rad] subtended by two consecutive route points on an
        arc.

    A query writes the start's edges into its own copy of the graph's
    arrays, so a graph may be shared between threads (:func:`shared_graph`).
    A query whose start or goal lies inside an inflated circle builds a
    graph of its own (the cost of a build).

    """

    def __init__(self, circles: np.ndarray, bounds: Optional[Bounds] = None,
                 hard_radii: Optional[np.ndarray] = None, arc_step_rad: float = 0.2):
        circles = np.asarray(circles, dtype=float).reshape(-1, 3)
        if np.any(circles[:, 2] <= 0.0) or not np.all(np.isfinite(circles)):
            raise ValueError('circles need finite centres and positive radii')
        if hard_radii is None:
            hard_radii = circles[:, 2].copy()
        hard_radii = np.asarray(hard_radii, dtype=float).reshape(-1)
        if hard_radii.shape != (len(circles),):
            raise ValueError('hard_radii must have one radius per circle')
        if not arc_step_rad > 0.0:
            raise ValueError('arc_step_rad must be positive')
        self.circles = circles
        self.hard_radii = np.minimum(hard_radii, circles[:, 2])
        self.bounds = bounds
        self.arc_step_rad = float(arc_step_rad)
        scale = 1.0
        if len(circles):
            scale = max(scale, float(np.abs(circles).max()))
        if bounds is not None:
            scale = max(scale, abs(bounds.x_min), abs(bounds.x_max),
                        abs(bounds.y_min), abs(bounds.y_max))
        self._tol = REL_TOL * scale
        delta = circles[None, :, :2] - circles[:, None, :2]
        dist = np.sqrt(np.einsum('ijd,ijd->ij', delta, delta))
        self._keep = keep = _drop_nested(circles, dist)
        self._c = circles[keep]
        if len(keep) < len(circles):
            delta, dist = delta[keep][:, keep], dist[keep][:, keep]
        self._blk_lo, self._blk_hi = _blocked_intervals(self._c, delta, dist, bounds)
        self._build_static(delta, dist)
        self._circ6 = np.tile(np.arange(len(keep)), 6)

    # ------------------------------------------------------------------ static part

    def _build_static(self, delta: np.ndarray, dist: np.ndarray) -> None:
        """Build the circle-circle tangent segments and the arcs between their points."""
        c = self._c
        k = len(c)
        i, j = np.triu_indices(k, 1)
        ri, rj = c[i, 2], c[j, 2]
        d = dist[i, j]
        phi = np.arctan2(delta[i, j, 1], delta[i, j, 0])
        # External tangents exist for every pair (nested circles were dropped).
        alpha = np.arccos(np.minimum(np.maximum((ri - rj) / d, -1.0), 1.0))
        sep = d > ri + rj
        beta = np.arccos(np.minimum((ri + rj) / np.where(sep, d, ri + rj), 1.0))
        isp, jsp, bsp = i[sep], j[sep], beta[sep]
        phs = phi[sep]
        # Per candidate: circle a, circle b, angle on a, angle on b, sense at a, at b
        # when travelled a -> b.
        ca = np.concatenate((i, i, isp, isp))
        cb = np.concatenate((j, j, jsp, jsp))
        ta = np.concatenate((phi + alpha, phi - alpha, phs + bsp, phs - bsp))
        tb = np.concatenate((phi + alpha, phi - alpha, phs + bsp + np.pi, phs - bsp + np.pi))
        n_ext, n_int = len(i), len(isp)
        sa = np.concatenate((np.full(n_ext, CW), np.full(n_ext, CCW),
                             np.full(n_int, CW), np.full(n_int, CCW)))
        sb = np.concatenate((np.full(n_ext, CW), np.full(n_ext, CCW),
                             np.full(n_int, CCW), np.full(n_int, CW)))
        pa = c[ca, :2] + c[ca, 2][:, None] * _unit(ta)
        pb = c[cb, :2] + c[cb, 2][:, None] * _unit(tb)
        ok = (self._angles_free(ca, ta) & self._angles_free(cb, tb)
              & _inside_bounds(pa, self.bounds, self._tol)
              & _inside_bounds(pb, self.bounds, self._tol))
        idx = np.flatnonzero(ok)
        idx = idx[segments_clear(pa[idx], pb[idx], c)]
        m = len(idx)
        # Tangent points: the a-ends are points 0..m-1, the b-ends m..2m-1.
        p_circle = np.concatenate((ca[idx], cb[idx]))
        p_theta = np.mod(np.concatenate((ta[idx], tb[idx])), TWO_PI)
        p_xy = np.concatenate((pa[idx], pb[idx]))
        order = np.lexsort((p_theta, p_circle))
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        self._n_circle = p_circle[order]
        self._n_theta = p_theta[order]
        self._n_xy = p_xy[order]
        self._offset = np.searchsorted(self._n_circle, np.arange(k + 1))
        self._keys = self._n_circle * KEY_STRIDE + self._n_theta
        self._n = n = len(order)
        node_a, node_b = rank[:m], rank[m:]
        seg_w = np.hypot(*(pb[idx] - pa[idx]).T)
        s_a, s_b = sa[idx], sb[idx]
        # Segment a -> b enters b with sense s_b; b -> a reverses both senses.
        rows: Union[list, np.ndarray] = [2 * node_a + s_a, 2 * node_b + 1 - s_b]
        cols = [2 * node_b + s_b, 2 * node_a + 1 - s_a]
        wts = [seg_w, seg_w]
        # Arcs between consecutive points of each circle (cyclic).
        if n:
            nxt = np.arange(1, n + 1)
            last = self._offset[1:] - 1
            last = last[self._offset[1:] > self._offset[:-1]]
            nxt[last] = self._offset[self._n_circle[last]]
            arc = np.flatnonzero(nxt != np.arange(n))
            a_from, a_to = arc, nxt[arc]
            a_len = np.mod(self._n_theta[a_to] - self._n_theta[a_from], TWO_PI)
            good = self._arcs_clear(self._n_circle[a_from], self._n_theta[a_from], a_len)
            a_from, a_to, a_len = a_from[good], a_to[good], a_len[good]
            arc_w = c[self._n_circle[a_from], 2] * a_len
            rows += [2 * a_from + CCW, 2 * a_to + CW]
            cols += [2 * a_to + CCW, 2 * a_from + CW]
            wts += [arc_w, arc_w]
        rows = np.concatenate(rows)
        order = np.argsort(rows, kind='stable')
        self._g_data = np.concatenate(wts)[order]
        self._g_indices = np.concatenate(cols)[order].astype(np.int32)
        # One more row: the start of a query, 2 k slots that each query fills with
        # its edges in its own copy (unused slots: zero-cost loops on the start, harmless).
        size = 2 * n + 1
        self._g_nnz = len(rows)
        counts = np.bincount(rows, minlength=size)
        counts[-1] = 2 * k
        indptr = np.zeros(size + 1, dtype=np.int32)
        np.cumsum(counts, out=indptr[1:])
        self._g_indptr = indptr
        self._g_rows = np.concatenate((rows[order], np.full(2 * k, size - 1))) // 2
        self._g_data = np.concatenate((self._g_data, np.zeros(2 * k)))
        self._g_indices = np.concatenate((self._g_indices, np.full(2 * k, size - 1, np.int32)))

    def _arcs_clear(self, circle: np.ndarray, start: np.ndarray,
                    length: np.ndarray) -> np.ndarray:
        """
        Return True where the CCW arc ``start``..``start+length`` [rad] is free.

        ``start`` is in [0, 2 pi). An arc is blocked when it overlaps (by more
        than ``ANG_TOL``) a part of its circle that lies inside another
        circle or outside the bounds.
        """
        key = circle * KEY_STRIDE + start
        j = np.searchsorted(self._blk_hi, key + ANG_TOL, side='right')
        j_ok = j < len(self._blk_lo)
        nxt = self._blk_lo[np.minimum(j, len(self._blk_lo) - 1)] if len(self._blk_lo) else key
        return ~(j_ok & (nxt < key + length - ANG_TOL))

    def _angles_free(self, circle: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Return True where angle ``theta`` [rad] of ``circle`` is in no blocked arc."""
        if len(self._blk_lo) == 0:
            return np.ones(len(circle), dtype=bool)
        key = circle * KEY_STRIDE + np.mod(theta, TWO_PI)
        j = np.maximum(np.searchsorted(self._blk_lo, key, side='right') - 1, 0)
        return ~((key > self._blk_lo[j] + ANG_TOL) & (key < self._blk_hi[j] - ANG_TOL))

    @property
    def node_count(self) -> int:
        """Return the number of tangent points of the static graph."""
        return self._n

    @property
    def edge_count(self) -> int:
        """Return the number of directed edges of the static graph."""
        return len(self._g_data)

    # ------------------------------------------------------------------ queries

    def shortest_route(self, start, goal) -> Optional[Route]:
        """
        Return the shortest route from ``start`` to ``goal`` [m], or None if none exists.

        None means: start or goal outside the bounds or inside a hard radius,
        or every path is blocked (goal enclosed, start boxed in, cut off by
        the bounds). A start or goal inside an inflated circle but outside
        its hard radius shrinks that circle, for this query only, to just
        below the distance of the point (never below the hard radius).
        """
        ends = np.array((start, goal), dtype=float).reshape(2, 2)
        if not _inside_bounds(ends, self.bounds, self._tol).all():
            return None
        if len(self.circles) == 0:
            return _make_route([('seg', ends[0], ends[1])], self.arc_step_rad)
        rel = ends[:, None, :] - self.circles[None, :, :2]
        dist = np.sqrt(np.einsum('ekd,ekd->ek', rel, rel)).min(axis=0)
        if np.any(dist < self.hard_radii * (1.0 - REL_TOL)):
            return None
        inside = dist < self.circles[:, 2] * (1.0 - REL_TOL)
        if inside.any():
            shrunk = self.circles.copy()
            new_r = np.minimum(np.maximum(self.hard_radii, dist * (1.0 - SHRINK_REL)), dist)
            shrunk[inside, 2] = new_r[inside]
            graph = TangentGraph(shrunk, self.bounds, self.hard_radii, self.arc_step_rad)
            return graph._query(ends, rel[:, graph._keep])
        return self._query(ends, rel[:, self._keep])

    def _neighbour(self, circle: np.ndarray, theta: np.ndarray,
                   forward: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the nearest static point on ``circle`` CCW (``forward``) or CW of ``theta``.

        Returns ``(node index, or -1 when the circle has no point; angle
        [rad] of the arc from ``theta`` to that point in that direction)``.
        """
        if self._n == 0:
            return np.full(len(circle), -1), np.zeros(len(circle))
        lo = self._offset[circle]
        hi = self._offset[circle + 1]
        key = circle * KEY_STRIDE + theta
        after = np.searchsorted(self._keys, key, side='left')
        after = np.where(after >= hi, lo, after)
        before = np.searchsorted(self._keys, key, side='right') - 1
        before = np.where(before < lo, hi - 1, before)
        node = np.where(hi > lo, np.where(forward, after, before), -1)
        step = self._n_theta[np.maximum(node, 0)] - theta
        return node, np.mod(np.where(forward, step, -step), TWO_PI)

    def _query(self, ends: np.ndarray, rel: np.ndarray) -> Optional[Route]:
        """
        Return the shortest route between ``ends`` ``(2, 2)`` [m], both outside every circle.

        ``rel`` ``(2, k, 2)`` is ``end - centre`` [m] for this graph's circles.
        """
        c = self._c
        k = len(c)
        start, goal = ends
        r = c[:, 2]
        # Tangent points, flat index f = end * 2k + sense * k + circle
        # (end: start, goal; sense: CCW, CW at the tangent point).
        dist2 = np.einsum('ekd,ekd->ek', rel, rel)
        gamma = np.arccos(np.minimum(r / np.sqrt(np.maximum(dist2, 1e-300)), 1.0))
        phi = np.arctan2(rel[..., 1], rel[..., 0])
        theta = np.mod(phi[:, None, :] + _END_SENSE_SIGN * gamma[:, None, :], TWO_PI).ravel()
        tangent = np.sqrt(np.maximum(dist2 - r * r, 0.0))
        circ = self._circ6[:4 * k]
        pts = np.empty((4 * k, 2))
        pts[:, 0] = c[circ, 0] + r[circ] * np.cos(theta)
        pts[:, 1] = c[circ, 1] + r[circ] * np.sin(theta)
        cand = np.flatnonzero(self._angles_free(circ, theta)
                              & _inside_bounds(pts, self.bounds, self._tol))
        # Segments start -> point, point -> goal, and start -> goal last.
        a = np.concatenate((ends[cand // (2 * k)], goal[None, :]))
        b = np.concatenate((pts[cand], start[None, :]))
        clear = segments_clear(a, b, c)
        if clear[-1]:
            return _make_route([('seg', start, goal)], self.arc_step_rad)
        ok = cand[clear[:-1]]
        # Arc from each tangent point to the next static point along the sense (start),
        # or from the previous one (goal); then start and goal on one circle, one arc.
        forward = _FORWARD[k][ok]
        node, arc = self._neighbour(circ[ok], theta[ok], forward)
        has = node >= 0
        ok, node, arc, forward = ok[has], node[has], arc[has], forward[has]
        lo = np.where(forward, theta[ok], self._n_theta[node] if len(node) else 0.0)
        is_clear = np.zeros(4 * k, dtype=bool)
        is_clear[cand[clear[:-1]]] = True
        both = np.flatnonzero(is_clear[:2 * k] & is_clear[2 * k:])  # sense * k + circle
        b_from = np.where(both < k, both, both + 2 * k)   # start CCW / goal CW
        b_to = np.where(both < k, both + 2 * k, both)     # goal CCW / start CW
        b_arc = np.mod(theta[b_to] - theta[b_from], TWO_PI)
        free = self._arcs_clear(np.concatenate((circ[ok], circ[both])),
                                np.concatenate((lo, theta[b_from])),
                                np.concatenate((arc, b_arc)))
        n_ok = len(ok)
        best_cost = np.inf
        best = None
        both, b_arc = both[free[n_ok:]], b_arc[free[n_ok:]]
        if len(both):
            i = both % k
            cost = tangent[0, i] + r[i] * b_arc + tangent[1, i]
            m = int(np.argmin(cost))
            best_cost = cost[m]
            f, i = both[m], i[m]
            best = [('seg', start, pts[f]),
                    ('arc', i, theta[f], _signed(f // k, b_arc[m])),
                    ('seg', pts[f + 2 * k], goal)]
        ok, node, arc = ok[free[:n_ok]], node[free[:n_ok]], arc[free[:n_ok]]
        sense = (ok // k) % 2
        i = ok % k
        cost = tangent[ok // (2 * k), i] + r[i] * arc
        graph_node = 2 * node + sense
        s_e = np.flatnonzero(ok < 2 * k)
        g_e = np.flatnonzero(ok >= 2 * k)
        if len(s_e) and len(g_e):
            found = self._search(graph_node[s_e], cost[s_e], graph_node[g_e], cost[g_e],
                                 start, goal, best_cost)
            if found is not None:
                m, pred = found
                m = g_e[m]
                chain = self._chain(pred, graph_node[m])
                e = s_e[int(np.flatnonzero(graph_node[s_e] == chain[0])[0])]
                best = [('seg', start, pts[ok[e]]),
                        ('arc', i[e], theta[ok[e]], _signed(sense[e], arc[e]))]
                best += self._chain_pieces(chain)
                best += [('arc', i[m], self._n_theta[node[m]], _signed(sense[m], arc[m])),
                         ('seg', pts[ok[m]], goal)]
        if best is None:
            return None
        return _make_route(best, self.arc_step_rad, c)

    def _search(self, targets: np.ndarray, costs: np.ndarray, last: np.ndarray,
                last_costs: np.ndarray, start: np.ndarray, goal: np.ndarray,
                best_cost: float) -> Optional[Tuple[int, np.ndarray]]:
        """
        Return the shortest way from the query's start through the graph to its goal.

        The start is the last graph node; its edges to ``targets`` (cost
        ``costs`` [m], at most ``2 k``) are written into its row of a copy of
        the graph's arrays for this query; from graph node ``last[m]`` the
        goal is ``last_costs[m]`` [m] away. Returns ``(m, predecessors of a
        shortest-path tree from the start)`` for the best ``m``, or None when
        no way through the graph is shorter than ``best_cost`` [m].

        The search is goal-directed: A* with the straight distance to the goal
        as its heuristic ``h``, run as a Dijkstra on the reduced costs
        ``w(u, v) - h(u) + h(v) >= 0`` (a tangent segment or an arc is never
        shorter than the straight line), which reach a point at its route
        length from the start plus ``h`` minus ``h(start)``. It first looks only
        at points through which a route is at most ``SEARCH_BOUND_FACTORS[0]``
        times the straight distance (and shorter than ``best_cost``): a way
        found within that bound is the shortest, since every other one passes
        a point beyond it. Only when none is found is the bound widened.
        """
        size = len(self._g_indptr) - 1
        lo = self._g_nnz
        # the query's own copy: a graph shared between threads is never written
        data = self._g_data.copy()
        indices = self._g_indices.copy()
        data[lo:lo + len(costs)] = costs
        indices[lo:lo + len(costs)] = targets
        h = np.empty(self._n + 1)
        h[:self._n] = np.hypot(self._n_xy[:, 0] - goal[0], self._n_xy[:, 1] - goal[1])
        h_start = h[self._n] = math.hypot(goal[0] - start[0], goal[1] - start[1])
        reduced = np.maximum(data - h[self._g_rows] + h[indices // 2], 0.0)
        graph = csr_matrix((reduced, indices, self._g_indptr), shape=(size, size))
        h_last = h[last // 2]
        bounds = [min(best_cost, f * h_start) for f in SEARCH_BOUND_FACTORS]
        for limit in sorted(set(bounds + [best_cost])):
            dist, pred = dijkstra(graph, directed=True, indices=size - 1,
                                  return_predecessors=True,
                                  limit=limit - h_start + self._tol)
            total = dist[last] + h_start - h_last + last_costs
            m = int(np.argmin(total))
            if total[m] <= limit:
                return (m, pred) if total[m] < best_cost else None
            if limit >= best_cost:
                return None
        return None

    def _chain(self, pred: np.ndarray, last: int) -> list:
        """Return the graph nodes of the search's shortest path from the start to ``last``."""
        chain = [int(last)]
        while pred[chain[-1]] != 2 * self._n:
            chain.append(int(pred[chain[-1]]))
        chain.reverse()
        return chain

    def _chain_pieces(self, chain: list) -> list:
        """Return the segments and arcs joining consecutive graph nodes of ``chain``."""
        pieces: List[Tuple[Any, ...]] = []
        for u, v in zip(chain[:-1], chain[1:]):
            a, b = u // 2, v // 2
            if self._n_circle[a] == self._n_circle[b]:
                sense = u % 2
                step = self._n_theta[b] - self._n_theta[a]
                arc = np.mod(step if sense == CCW else -step, TWO_PI)
                pieces.append(('arc', self._n_circle[a], self._n_theta[a], _signed(sense, arc)))
            else:
                pieces.append(('seg', self._n_xy[a], self._n_xy[b]))
        return pieces


_END_SENSE_SIGN = np.array([[1.0, -1.0], [-1.0, 1.0]])[:, :, None]
"""Sign of the tangent half-angle per [end, sense]: CCW from the start is ``phi + gamma``."""


class _ForwardMasks(dict):
    """Cache of the per-circle-count masks: which tangent points look CCW for a neighbour."""

    def __missing__(self, k: int) -> np.ndarray:
        """Return the ``(4 k,)`` mask [start CCW, start CW, goal CCW, goal CW] x circles."""
        mask = np.repeat(np.array([True, False, False, True]), k)
        self[k] = mask
        return mask


_FORWARD = _ForwardMasks()


def _signed(sense: int, arc: float) -> float:
    """Return the arc angle [rad] signed by the sense (+ CCW, - CW)."""
    return float(arc) if sense == CCW else -float(arc)


def _make_route(pieces, arc_step_rad: float, circles: Optional[np.ndarray] = None) -> Route:
    """
    Return the Route sampling ``pieces``: ``('seg', start, end)`` and ``('arc', ...)``.

    An arc piece is ``('arc', circle index, theta0 [rad], signed dtheta
    [rad])``; it is split into equal steps of at most ``arc_step_rad``.
    Zero-length pieces are dropped.
    """
    x, y = float(pieces[0][1][0]), float(pieces[0][1][1])
    xs, ys, s, curve = [x], [y], [0.0], []
    for piece in pieces:
        if piece[0] == 'seg':
            x1, y1 = float(piece[2][0]), float(piece[2][1])
            length = math.hypot(x1 - xs[-1], y1 - ys[-1])
            if length > 0.0:
                xs.append(x1)
                ys.append(y1)
                s.append(s[-1] + length)
                curve.append(_STRAIGHT)
            continue
        theta0, dtheta = float(piece[2]), float(piece[3])
        if dtheta == 0.0:
            continue
        assert circles is not None, 'arc pieces come with their circles'
        cx, cy, r = circles[piece[1]].tolist()
        steps = max(1, math.ceil(abs(dtheta) / arc_step_rad - 1e-12))
        sub = dtheta / steps
        step_len = r * abs(sub)
        for q in range(steps):
            theta = theta0 + (q + 1) * sub
            xs.append(cx + r * math.cos(theta))
            ys.append(cy + r * math.sin(theta))
            s.append(s[-1] + step_len)
            curve.append((cx, cy, r, theta0 + q * sub, sub))
    if len(xs) == 1:
        xs.append(x)
        ys.append(y)
        s.append(0.0)
        curve.append(_STRAIGHT)
    points = np.empty((len(xs), 2))
    points[:, 0] = xs
    points[:, 1] = ys
    return Route(points=points, s=np.array(s), length_m=s[-1], pieces=np.array(curve))


_STRAIGHT = (0.0, 0.0, 0.0, 0.0, 0.0)


_GRAPHS = Memo(GRAPH_CACHE_SIZE)


def shared_graph(circles: np.ndarray, bounds: Optional[Bounds] = None,
                 hard_radii: Optional[np.ndarray] = None) -> TangentGraph:
    """
    Return the :class:`TangentGraph` of these arguments, built once for the last few.

    The last :data:`GRAPH_CACHE_SIZE` graphs are kept; a graph answers
    every query as a new one would (it holds no state between queries).
    """
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    hard = None if hard_radii is None else np.asarray(hard_radii, dtype=float).reshape(-1)
    key = (circles.tobytes(), bounds, None if hard is None else hard.tobytes())
    found, graph = _GRAPHS.get(key)
    if not found:
        graph = TangentGraph(circles, bounds, hard)
        _GRAPHS.put(key, graph)
    return graph


def shortest_route(start, goal, circles, bounds: Optional[Bounds] = None,
                   hard_radii=None) -> Optional[Route]:
    """
    Return the shortest route from ``start`` to ``goal`` [m] around ``circles``.

    One-shot form of :class:`TangentGraph` (see there for the arguments);
    None when no route exists.
    """
    return TangentGraph(circles, bounds, hard_radii).shortest_route(start, goal)
