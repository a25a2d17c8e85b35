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
from typing import Optional, Tuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .model import Bounds

TWO_PI = 2.0 * np.pi
REL_TOL = 1e-9
"""Relative tolerance of the segment/circle and bounds tests."""
ANG_TOL = 1e-9
"""Angular tolerance of the arc/blocked-interval tests [rad]."""
SHRINK_REL = 1e-6
"""A circle holding the start or goal is shrunk to this far below it (relative)."""

CCW = 0
CW = 1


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
    np.clip(t, 0.0, 1.0, out=t)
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


def _drop_nested(circles: np.ndarray) -> np.ndarray:
    """Return the indices of circles not contained in another one (one of equal copies)."""
    k = len(circles)
    if k < 2:
        return np.arange(k)
    c = circles[:, :2]
    r = circles[:, 2]
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    tol = REL_TOL * np.maximum(r[:, None], r[None, :])
    # inside[i, j]: circle i lies in circle j.
    inside = d + r[:, None] <= r[None, :] + tol
    same = inside & inside.T
    idx = np.arange(k)
    # Of two equal circles, the lower index survives.
    inside &= ~(same & (idx[:, None] < idx[None, :]))
    np.fill_diagonal(inside, False)
    return np.flatnonzero(~inside.any(axis=1))


def _blocked_intervals(circles: np.ndarray,
                       bounds: Optional[Bounds]) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return per-circle arcs ``(start, length)`` [rad] covered by other circles or walls.

    Both arrays are ``(k, b)``, padded with length ``-1`` (never blocks). A
    length of ``4 pi`` blocks the whole circle.
    """
    k = len(circles)
    c = circles[:, :2]
    r = circles[:, 2]
    starts = []
    lengths = []
    if k > 1:
        dx = c[None, :, 0] - c[:, None, 0]
        dy = c[None, :, 1] - c[:, None, 1]
        d = np.hypot(dx, dy)
        ri = r[:, None]
        rj = r[None, :]
        overlap = (d < ri + rj) & (d > np.abs(ri - rj))
        np.fill_diagonal(overlap, False)
        cos_b = (ri * ri + d * d - rj * rj) / np.where(overlap, 2.0 * ri * d, 1.0)
        half = np.arccos(np.clip(cos_b, -1.0, 1.0))
        phi = np.arctan2(dy, dx)
        starts.append(phi - half)
        lengths.append(np.where(overlap, 2.0 * half, -1.0))
    if bounds is not None:
        # (offset of the wall normal [rad], signed limit of cos) per wall:
        # blocked where cos(theta - offset) < (wall - centre) / r for min walls.
        walls = ((0.0, (bounds.x_min - c[:, 0]) / r, True),
                 (0.0, (bounds.x_max - c[:, 0]) / r, False),
                 (0.5 * np.pi, (bounds.y_min - c[:, 1]) / r, True),
                 (0.5 * np.pi, (bounds.y_max - c[:, 1]) / r, False))
        for offset, lim, is_min in walls:
            acos = np.arccos(np.clip(lim, -1.0, 1.0))
            if is_min:
                start = offset + acos
                length = TWO_PI - 2.0 * acos
                full = lim >= 1.0
            else:
                start = offset - acos
                length = 2.0 * acos
                full = lim <= -1.0
            length = np.where(full, 2.0 * TWO_PI, length)
            starts.append(start[:, None])
            lengths.append(length[:, None])
    if not starts:
        return np.zeros((k, 0)), np.zeros((k, 0))
    start = np.concatenate(starts, axis=1)
    length = np.concatenate(lengths, axis=1)
    length = np.where(length > 2.0 * ANG_TOL, length, -1.0)
    # Pack the real intervals to the left, keep only as many columns as needed.
    order = np.argsort(length <= 0.0, axis=1, kind='stable')
    start = np.take_along_axis(start, order, axis=1)
    length = np.take_along_axis(length, order, axis=1)
    width = int((length > 0.0).sum(axis=1).max()) if k else 0
    return np.mod(start[:, :width], TWO_PI), length[:, :width]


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
        keep = _drop_nested(circles)
        self._c = circles[keep]
        self._blk_start, self._blk_len = _blocked_intervals(self._c, bounds)
        self._build_static()

    # ------------------------------------------------------------------ static part

    def _build_static(self) -> None:
        """Build the circle-circle tangent segments and the arcs between their points."""
        c = self._c
        k = len(c)
        i, j = np.triu_indices(k, 1)
        ci, cj = c[i, :2], c[j, :2]
        ri, rj = c[i, 2], c[j, 2]
        delta = cj - ci
        d = np.hypot(delta[:, 0], delta[:, 1])
        phi = np.arctan2(delta[:, 1], delta[:, 0])
        # External tangents exist for every pair (nested circles were dropped).
        alpha = np.arccos(np.clip((ri - rj) / d, -1.0, 1.0))
        sep = d > ri + rj
        beta = np.arccos(np.clip((ri + rj) / np.where(sep, d, ri + rj), -1.0, 1.0))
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
        ok = (_inside_bounds(pa, self.bounds, self._tol)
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
        self._keys = self._n_circle * 8.0 + self._n_theta
        self._n = n = len(order)
        node_a, node_b = rank[:m], rank[m:]
        seg_w = np.hypot(*(pb[idx] - pa[idx]).T)
        s_a, s_b = sa[idx], sb[idx]
        # Segment a -> b enters b with sense s_b; b -> a reverses both senses.
        rows = [2 * node_a + s_a, 2 * node_b + 1 - s_b]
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
        size = 2 * n + 1
        graph = csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(size, size))
        graph.sort_indices()
        self._g_data = graph.data
        self._g_indices = graph.indices.astype(np.int32)
        self._g_indptr = graph.indptr.astype(np.int32)

    def _arcs_clear(self, circle: np.ndarray, start: np.ndarray,
                    length: np.ndarray) -> np.ndarray:
        """
        Return True where the CCW arc ``start``..``start+length`` [rad] is free.

        An arc is blocked when it overlaps (beyond ``ANG_TOL``) a part of its
        circle that lies inside another circle or outside the bounds.
        """
        if self._blk_start.shape[1] == 0 or len(circle) == 0:
            return np.ones(len(circle), dtype=bool)
        b0 = self._blk_start[circle]
        bl = self._blk_len[circle]
        real = bl > 0.0
        starts_in = np.mod(b0 - start[:, None], TWO_PI) < length[:, None] - ANG_TOL
        begins_in = np.mod(start[:, None] - b0, TWO_PI) < bl - ANG_TOL
        return ~((starts_in | begins_in) & real).any(axis=1)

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
        the bounds).
        """
        start = np.asarray(start, dtype=float).reshape(2)
        goal = np.asarray(goal, dtype=float).reshape(2)
        ends = np.stack((start, goal))
        if not _inside_bounds(ends, self.bounds, self._tol).all():
            return None
        if len(self.circles):
            dist = np.hypot(ends[:, None, 0] - self.circles[None, :, 0],
                            ends[:, None, 1] - self.circles[None, :, 1]).min(axis=0)
            if np.any(dist < self.hard_radii * (1.0 - REL_TOL)):
                return None
            inside = dist < self.circles[:, 2] * (1.0 - REL_TOL)
            if inside.any():
                shrunk = self.circles.copy()
                new_r = np.minimum(np.maximum(self.hard_radii, dist * (1.0 - SHRINK_REL)), dist)
                shrunk[inside, 2] = new_r[inside]
                graph = TangentGraph(shrunk, self.bounds, self.hard_radii, self.arc_step_rad)
                return graph._query(start, goal)
        return self._query(start, goal)

    def _point_tangents(self, p: np.ndarray, leaving: bool):
        """
        Return tangents from ``p`` to every circle: circle, angle, sense, length, ok.

        ``leaving`` True: travel is ``p -> tangent point`` (start); False:
        ``tangent point -> p`` (goal). The sense is the one of travel around
        the circle at the tangent point.
        """
        c = self._c
        k = len(c)
        rel = p[None, :] - c[:, :2]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        phi = np.arctan2(rel[:, 1], rel[:, 0])
        gamma = np.arccos(np.clip(c[:, 2] / np.maximum(dist, 1e-300), -1.0, 1.0))
        # Entry i is the CCW tangent point of circle i, entry k + i the CW one.
        sign = 1.0 if leaving else -1.0
        theta = np.concatenate((phi + sign * gamma, phi - sign * gamma))
        circle = np.concatenate((np.arange(k), np.arange(k)))
        sense = np.concatenate((np.full(k, CCW), np.full(k, CW)))
        q = c[circle, :2] + c[circle, 2][:, None] * _unit(theta)
        ok = _inside_bounds(q, self.bounds, self._tol)
        ok[ok] = segments_clear(np.broadcast_to(p, q[ok].shape), q[ok], c)
        length = np.hypot(q[:, 0] - p[0], q[:, 1] - p[1])
        return circle, np.mod(theta, TWO_PI), sense, length, ok

    def _neighbour(self, circle: np.ndarray, theta: np.ndarray,
                   forward: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the nearest static point on ``circle`` CCW (``forward``) or CW of ``theta``.

        Returns ``(node index or -1 when the circle has no point, CCW angle
        [rad] from the lower to the higher end of that arc)``.
        """
        if self._n == 0:
            return np.full(len(circle), -1), np.zeros(len(circle))
        lo = self._offset[circle]
        hi = self._offset[circle + 1]
        key = circle * 8.0 + theta
        keys = self._keys
        after = np.searchsorted(keys, key, side='left')
        after = np.where(after >= hi, lo, after)
        before = np.searchsorted(keys, key, side='right') - 1
        before = np.where(before < lo, hi - 1, before)
        node = np.where(forward, after, before)
        node = np.where(hi > lo, node, -1)
        safe = np.maximum(node, 0)
        ang = np.where(forward, self._n_theta[safe] - theta, theta - self._n_theta[safe])
        return node, np.mod(ang, TWO_PI)

    def _query(self, start: np.ndarray, goal: np.ndarray) -> Optional[Route]:
        """Return the shortest route for ends outside every circle of this graph."""
        c = self._c
        best_cost = np.inf
        best = None  # pieces of the best direct (graph-free) candidate
        if segments_clear(start[None], goal[None], c)[0]:
            best_cost = float(np.hypot(*(goal - start)))
            best = [('seg', start, goal)]
        if len(c) == 0:
            return None if best is None else _make_route(best, self.arc_step_rad)
        sc, st, ss, sl, sok = self._point_tangents(start, leaving=True)
        gc, gt, gs, gl, gok = self._point_tangents(goal, leaving=False)
        # Start tangent point -> next static point along its sense.
        s_idx = np.flatnonzero(sok)
        s_node, s_arc = self._neighbour(sc[s_idx], st[s_idx], ss[s_idx] == CCW)
        keep = s_node >= 0
        s_idx, s_node, s_arc = s_idx[keep], s_node[keep], s_arc[keep]
        arc_lo = np.where(ss[s_idx] == CCW, st[s_idx], self._n_theta[s_node])
        keep = self._arcs_clear(sc[s_idx], arc_lo, s_arc)
        s_idx, s_node, s_arc = s_idx[keep], s_node[keep], s_arc[keep]
        s_cost = sl[s_idx] + c[sc[s_idx], 2] * s_arc
        s_target = 2 * s_node + ss[s_idx]
        # Previous static point along its sense -> goal tangent point.
        g_idx = np.flatnonzero(gok)
        g_node, g_arc = self._neighbour(gc[g_idx], gt[g_idx], gs[g_idx] == CW)
        keep = g_node >= 0
        g_idx, g_node, g_arc = g_idx[keep], g_node[keep], g_arc[keep]
        arc_lo = np.where(gs[g_idx] == CCW, self._n_theta[g_node], gt[g_idx])
        keep = self._arcs_clear(gc[g_idx], arc_lo, g_arc)
        g_idx, g_node, g_arc = g_idx[keep], g_node[keep], g_arc[keep]
        g_cost = gl[g_idx] + c[gc[g_idx], 2] * g_arc
        g_source = 2 * g_node + gs[g_idx]
        # Start and goal tangent to the same circle with the same sense: one arc.
        both = sok & gok
        both_arc = np.mod(np.where(ss == CCW, gt - st, st - gt), TWO_PI)
        both[both] = self._arcs_clear(sc[both], np.where(ss == CCW, st, gt)[both],
                                      both_arc[both])
        if both.any():
            cost = sl + c[sc, 2] * both_arc + gl
            cost = np.where(both, cost, np.inf)
            m = int(np.argmin(cost))
            if cost[m] < best_cost:
                best_cost = float(cost[m])
                best = [('seg', start, _circle_point(c[sc[m]], st[m])),
                        ('arc', sc[m], st[m], _signed(ss[m], both_arc[m])),
                        ('seg', _circle_point(c[sc[m]], gt[m]), goal)]
        via = None
        if len(s_target) and len(g_source):
            dist, pred = self._dijkstra(s_target, s_cost)
            total = dist[g_source] + g_cost
            m = int(np.argmin(total))
            if total[m] < best_cost:
                best_cost = float(total[m])
                via = (m, pred)
        if via is not None:
            best = self._graph_pieces(start, goal, via[1], g_source[via[0]],
                                      (sc[s_idx], st[s_idx], ss[s_idx], s_target),
                                      (gc[g_idx[via[0]]], gt[g_idx[via[0]]],
                                       gs[g_idx[via[0]]], g_arc[via[0]]))
        if best is None:
            return None
        return _make_route(best, self.arc_step_rad, c)

    def _dijkstra(self, targets: np.ndarray, costs: np.ndarray):
        """Return distances and predecessors from the start (the last graph node)."""
        size = 2 * self._n + 1
        data = np.concatenate((self._g_data, costs))
        indices = np.concatenate((self._g_indices, targets.astype(np.int32)))
        indptr = self._g_indptr.copy()
        indptr[-1] += len(costs)
        graph = csr_matrix((data, indices, indptr), shape=(size, size))
        return dijkstra(graph, directed=True, indices=size - 1, return_predecessors=True)

    def _graph_pieces(self, start, goal, pred, last, start_edges, goal_edge):
        """Return the pieces of a route through the graph, ending at node ``last``."""
        size = 2 * self._n + 1
        chain = [int(last)]
        while True:
            prev = int(pred[chain[-1]])
            if prev == size - 1:
                break
            chain.append(prev)
        chain.reverse()
        c = self._c
        s_circ, s_theta, s_sense, s_target = start_edges
        e = int(np.flatnonzero(s_target == chain[0])[0])
        first = chain[0] // 2
        pieces = [('seg', start, _circle_point(c[s_circ[e]], s_theta[e]))]
        arc = np.mod((self._n_theta[first] - s_theta[e]) * (1 - 2 * s_sense[e]), TWO_PI)
        pieces.append(('arc', s_circ[e], s_theta[e], _signed(s_sense[e], arc)))
        for u, v in zip(chain[:-1], chain[1:]):
            a, b = u // 2, v // 2
            if self._n_circle[a] == self._n_circle[b]:
                sense = u % 2
                arc = np.mod((self._n_theta[b] - self._n_theta[a]) * (1 - 2 * sense), TWO_PI)
                pieces.append(('arc', self._n_circle[a], self._n_theta[a], _signed(sense, arc)))
            else:
                pieces.append(('seg', self._n_xy[a], self._n_xy[b]))
        g_circ, g_theta, g_sense, g_arc = goal_edge
        last_node = chain[-1] // 2
        pieces.append(('arc', g_circ, self._n_theta[last_node], _signed(g_sense, g_arc)))
        pieces.append(('seg', _circle_point(c[g_circ], g_theta), goal))
        return pieces


def _circle_point(circle: np.ndarray, theta: float) -> np.ndarray:
    """Return the point [m] of ``circle`` ``[cx, cy, r]`` at angle ``theta`` [rad]."""
    return circle[:2] + circle[2] * np.array([np.cos(theta), np.sin(theta)])


def _signed(sense: int, arc: float) -> float:
    """Return the arc angle [rad] signed by the sense (+ CCW, - CW)."""
    return float(arc) if sense == CCW else -float(arc)


def _make_route(pieces, arc_step_rad: float, circles: Optional[np.ndarray] = None) -> Route:
    """Return the Route sampling ``pieces`` (segments and arcs, zero-length ones dropped)."""
    points = [np.asarray(pieces[0][1], dtype=float)]
    s = [0.0]
    curve = []
    for piece in pieces:
        if piece[0] == 'seg':
            end = np.asarray(piece[2], dtype=float)
            length = float(np.hypot(*(end - points[-1])))
            if length > 0.0:
                points.append(end)
                s.append(s[-1] + length)
                curve.append((0.0, 0.0, 0.0, 0.0, 0.0))
            continue
        _, circle, theta0, dtheta = piece
        if dtheta == 0.0:
            continue
        cx, cy, r = circles[circle]
        steps = max(1, int(np.ceil(abs(dtheta) / arc_step_rad - 1e-12)))
        sub = dtheta / steps
        for q in range(1, steps + 1):
            theta = theta0 + q * sub
            points.append(np.array([cx + r * np.cos(theta), cy + r * np.sin(theta)]))
            s.append(s[-1] + r * abs(sub))
            curve.append((cx, cy, r, theta0 + (q - 1) * sub, sub))
    if len(points) == 1:
        points.append(points[0].copy())
        s.append(0.0)
        curve.append((0.0, 0.0, 0.0, 0.0, 0.0))
    return Route(points=np.array(points), s=np.array(s), length_m=float(s[-1]),
                 pieces=np.array(curve))


def shortest_route(start, goal, circles, bounds: Optional[Bounds] = None,
                   hard_radii=None) -> Optional[Route]:
    """
    Return the shortest route from ``start`` to ``goal`` [m] around ``circles``.

    One-shot form of :class:`TangentGraph` (see there for the arguments);
    None when no route exists.
    """
    return TangentGraph(circles, bounds, hard_radii).shortest_route(start, goal)
