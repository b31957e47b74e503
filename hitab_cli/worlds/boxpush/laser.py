"""The Pioneer's laser: casting a scan and extracting lines by split-and-merge.

Line extraction works in the sensor frame: x ahead, y to the left, origin at the laser.
A line's `angle` is measured from the sensor's lateral (y) axis, positive when its left end
is further ahead, which is the sign convention of BoxAngle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Consecutive points further apart than this (m), or than 2.5 ray spacings at their range,
#: start a new cluster (a depth jump at an occluding edge).
JUMP = 0.06
#: Fewest points a line may be fitted to.
MIN_POINTS = 5
#: Shortest extracted line that counts as the box (m); keeps Flockbot arcs out.
MIN_LENGTH = 0.3
#: Collinear segments are merged when their directions differ by at most this (rad) ...
MERGE_ANGLE = math.radians(4.0)
#: ... and the gap between them (m) is at most this (bridges a Flockbot's occlusion).
MERGE_GAP = 0.5
#: Forward cone (rad, half-width) for the DistanceToBox fallback when no line is found.
FALLBACK_CONE = math.radians(10.0)


@dataclass(frozen=True)
class Line:
    """A fitted line segment in the sensor frame: endpoints, direction angle and support."""

    start: tuple[float, float]
    end: tuple[float, float]
    angle: float       # rad from the lateral axis, > 0 when the left end is ahead
    distance: float    # perpendicular distance from the sensor origin (m)
    length: float      # extent of its points along the line (m)
    points: int


def ray_angles(n: int) -> np.ndarray:
    """Bearings (rad, sensor frame, right to left) of an `n`-ray 180-degree scan."""
    return np.linspace(-math.pi / 2, math.pi / 2, n)


def cast(space, origin, heading: float, angles, max_range: float, shape_filter) -> np.ndarray:
    """True ranges of rays from `origin` (world) at `heading + angles`; inf where nothing is hit.

    Uses pymunk's `segment_query_first` per ray (`space` is a pymunk Space; `shape_filter`
    keeps the scanning robot out of its own scan). The reference for `cast_geometry`.
    """
    ox, oy = origin
    out = np.full(len(angles), np.inf)
    query = space.segment_query_first
    for i, a in enumerate(angles):
        t = heading + float(a)
        hit = query((ox, oy), (ox + max_range * math.cos(t), oy + max_range * math.sin(t)),
                    0.0, shape_filter)
        if hit is not None:
            out[i] = hit.alpha * max_range
    return out


def cast_geometry(origin, heading: float, angles, max_range: float, edges: np.ndarray,
                  circles: np.ndarray) -> np.ndarray:
    """Like `cast`, vectorized: true ranges against polygon `edges` and `circles`.

    `edges` is an (n, 4) array of world segments (x0, y0, x1, y1), `circles` an (m, 3) array
    (x, y, radius); returns inf where no ray hits within `max_range`.
    """
    ox, oy = float(origin[0]), float(origin[1])
    t = heading + np.asarray(angles, dtype=float)
    dx, dy = np.cos(t)[:, None], np.sin(t)[:, None]
    best = np.full(len(t), np.inf)
    if len(edges):
        px, py = edges[:, 0] - ox, edges[:, 1] - oy
        ex, ey = edges[:, 2] - edges[:, 0], edges[:, 3] - edges[:, 1]
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = (px * ey - py * ex) / den
            s = (px * dy - py * dx) / den
        ok = (np.abs(den) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (dist >= 0.0)
        best = np.minimum(best, np.where(ok, dist, np.inf).min(axis=1))
    if len(circles):
        cx, cy, r = circles[:, 0] - ox, circles[:, 1] - oy, circles[:, 2]
        b = dx * cx + dy * cy
        disc = b * b - (cx * cx + cy * cy - r * r)
        root = np.sqrt(np.maximum(disc, 0.0))
        near = b - root
        # From inside a circle the ray leaves through the far side.
        dist = np.where(near >= 0.0, near, b + root)
        ok = (disc >= 0.0) & (dist >= 0.0)
        best = np.minimum(best, np.where(ok, dist, np.inf).min(axis=1))
    return np.where(best <= max_range, best, np.inf)


#: Shapes whose half-extent (m) is at least this are never culled (the cull margin below
#: only bounds the rounding of `cast_geometry` for shapes smaller than this).
CULL_MAX_REACH = 20.0
#: A shape of at most this half-extent (m), at least _WINDOW_CLEARANCE (m) from the laser,
#: is only cast against the rays within _WINDOW_MARGIN (rad) of the bearings it covers; far
#: wider than the rounding of `cast_geometry`, so every ray left out would miss it there too.
_WINDOW_MAX_REACH = 1.0
_WINDOW_CLEARANCE = 0.05
_WINDOW_MARGIN = 0.01
#: Up to this many (laser, shape) pairs, culling tests them all rather than a grid's.
_BRUTE_PAIRS = 20000
#: (pair, ray) elements per vectorized block of `cast_many`.
_CAST_BLOCK = 1 << 17
_NEIGHBOURS = np.array([-1, -1, -1, 0, 0, 0, 1, 1, 1]), np.array([-1, 0, 1] * 3)


def _cull_radius(reach: np.ndarray, max_range: float) -> np.ndarray:
    """Centre distance beyond which a shape of half-extent `reach` cannot be hit in range.

    Besides `max_range + reach`, it allows for the rounding of `cast_geometry` on rays nearly
    parallel to an edge (which grows with the edge's length and distance); inf where no such
    bound is claimed (huge shapes, non-finite values), i.e. the shape is never culled.
    """
    slack = 2e-2 * reach
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        radius = (max_range + reach + slack * max_range + 1e-6 * max_range + 1e-9) \
            / (1.0 - 1e-6 - slack) * (1.0 + 1e-9)
    ok = (reach < CULL_MAX_REACH) & np.isfinite(radius) & (radius >= 0.0)
    return np.where(ok, radius, np.inf)


def _near_pairs(origins: np.ndarray, centers: np.ndarray, radius: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """(laser, shape) index pairs, laser-major, with the shape's centre within its `radius`.

    Unless there are few pairs, shapes with a finite radius are binned in a grid of cells as
    large as the largest such radius, so each laser only looks at the shapes in its own and
    the 8 neighbouring cells.
    """
    n_lasers = len(origins)
    lasers, shapes = [], []
    small = np.flatnonzero(np.isfinite(radius))
    if len(small) and n_lasers and n_lasers * len(small) <= _BRUTE_PAIRS:
        ddx = centers[small, 0] - origins[:, :1]
        ddy = centers[small, 1] - origins[:, 1:]
        laser, k = (ddx * ddx + ddy * ddy <= radius[small] ** 2).nonzero()
        lasers.append(laser)
        shapes.append(small[k])
    elif len(small) and n_lasers:
        size = float(radius[small].max())
        size = size if size > 0.0 else 1.0
        cell = np.floor(centers[small] / size).astype(np.int64)
        base = cell.min(axis=0) - 1
        cell -= base
        rows = int(cell[:, 1].max()) + 2
        keys = cell[:, 0] * rows + cell[:, 1]
        order = np.argsort(keys, kind="stable")
        keys = keys[order]
        home = np.floor(origins / size).astype(np.int64) - base
        nx = home[:, :1] + _NEIGHBOURS[0]
        ny = home[:, 1:] + _NEIGHBOURS[1]
        wanted = np.where((nx >= 0) & (ny >= 0) & (ny < rows), nx * rows + ny, -1).ravel()
        lo = np.searchsorted(keys, wanted, "left")
        count = np.searchsorted(keys, wanted, "right") - lo
        total = int(count.sum())
        if total:
            laser = np.repeat(np.repeat(np.arange(n_lasers), 9), count)
            start = np.cumsum(count) - count
            shape = small[order[np.arange(total) + np.repeat(lo - start, count)]]
            ddx = centers[shape, 0] - origins[laser, 0]
            ddy = centers[shape, 1] - origins[laser, 1]
            near = ddx * ddx + ddy * ddy <= radius[shape] ** 2
            lasers.append(laser[near])
            shapes.append(shape[near])
    big = np.flatnonzero(~np.isfinite(radius))
    if len(big) and n_lasers:
        lasers.append(np.repeat(np.arange(n_lasers), len(big)))
        shapes.append(np.tile(big, n_lasers))
    if not lasers:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    laser, shape = np.concatenate(lasers), np.concatenate(shapes)
    if len(lasers) > 1:
        order = np.argsort(laser, kind="stable")
        laser, shape = laser[order], shape[order]
    return laser, shape


def _ray_windows(centre: np.ndarray, half: np.ndarray, ok: np.ndarray, angles: np.ndarray,
                 windows: bool) -> tuple[np.ndarray, np.ndarray]:
    """First and past-the-last ray within `half` of bearing `centre` (rad from the heading),
    per pair, for increasing `angles`; all rays where not `ok`, or unless `windows`."""
    n_rays = len(angles)
    if not windows:
        return np.zeros(len(centre), dtype=np.int64), np.full(len(centre), n_rays)
    mid, span = (angles[0] + angles[-1]) / 2, angles[-1] - angles[0]
    with np.errstate(invalid="ignore"):
        centre = centre - 2 * np.pi * np.round((centre - mid) / (2 * np.pi))
        # Past half a turn either way, another copy of the bearings could reach the scan.
        ok = ok & (half + span / 2 < np.pi - _WINDOW_MARGIN) & np.isfinite(centre)
    first = np.where(ok, np.searchsorted(angles, centre - half, "left"), 0)
    stop = np.where(ok, np.searchsorted(angles, centre + half, "right"), n_rays)
    return first, stop


def _expand(first: np.ndarray, stop: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Elements (pair, ray) of the ray windows [first, stop) of the pairs, and the counts."""
    count = np.maximum(stop - first, 0)
    total = int(count.sum())
    pair = np.repeat(np.arange(len(count)), count)
    ray = np.arange(total) - np.repeat(np.cumsum(count) - count - first, count)
    return pair, ray, count


def _blocks(count: np.ndarray):
    """Slices of consecutive pairs with about _CAST_BLOCK elements each."""
    if not len(count):
        return
    ends = np.cumsum(count)
    cuts = np.searchsorted(ends, np.arange(_CAST_BLOCK, int(ends[-1]), _CAST_BLOCK), "left")
    lo = 0
    for hi in list(cuts + 1) + [len(count)]:
        if hi > lo:
            yield slice(lo, hi)
            lo = hi


def _pair_blocks(pair: np.ndarray, cell: np.ndarray, count: np.ndarray):
    """(pair, cell) index arrays of each block of `_blocks(count)`."""
    start = 0
    for blk in _blocks(count):
        size = int(count[blk].sum())
        yield pair[start:start + size], cell[start:start + size]
        start += size


def cast_many(origins, headings, angles, max_range: float, edges, circles, owners=None,
              edge_owners=None, circle_owners=None, cull: bool = True) -> np.ndarray:
    """The scans of many lasers at once: row i is `cast_geometry` of laser i, bit for bit.

    Laser i (at `origins[i]`, facing `headings[i]`) sees every edge and circle but those whose
    owner id (`edge_owners`, `circle_owners`) equals its own `owners[i]`; ids are integers
    >= 0, and -1 (the default) owns nothing and excludes nothing. With `cull`, shapes that
    cannot be hit within `max_range` are left out first, and small shapes are only cast
    against the rays near their bearings, so the cost grows with the nearby shapes alone.
    Returns an (n_lasers, n_rays) array of ranges, inf where nothing is hit.
    """
    origins = np.asarray(origins, dtype=float).reshape(-1, 2)
    headings = np.asarray(headings, dtype=float).reshape(-1)
    angles = np.asarray(angles, dtype=float).reshape(-1)
    edges = np.asarray(edges, dtype=float).reshape(-1, 4)
    circles = np.asarray(circles, dtype=float).reshape(-1, 3)
    n_lasers, n_rays, n_edges = len(origins), len(angles), len(edges)
    if len(headings) != n_lasers:
        raise ValueError(f"{n_lasers} origins but {len(headings)} headings")

    def ids(values, n):
        return np.full(n, -1, dtype=np.int64) if values is None \
            else np.asarray(values, dtype=np.int64).reshape(n)

    own = ids(owners, n_lasers)
    shape_owner = np.concatenate((ids(edge_owners, n_edges), ids(circle_owners, len(circles))))
    best = np.full((n_lasers, n_rays), np.inf)
    if n_lasers == 0 or n_rays == 0:
        return best

    if cull:
        centers = np.concatenate(((edges[:, :2] + edges[:, 2:]) / 2, circles[:, :2]))
        reach = np.concatenate((np.hypot(edges[:, 2] - edges[:, 0], edges[:, 3] - edges[:, 1])
                                / 2, np.abs(circles[:, 2])))
        laser, shape = _near_pairs(origins, centers, _cull_radius(reach, float(max_range)))
    else:
        laser = np.repeat(np.arange(n_lasers), len(shape_owner))
        shape = np.tile(np.arange(len(shape_owner)), n_lasers)
    mine = own[laser]
    seen = (mine < 0) | (shape_owner[shape] != mine)
    laser, shape = laser[seen], shape[seen]
    # Ray windows need increasing bearings (and, per pair below, a heading small enough that
    # heading + bearing is exact to far better than _WINDOW_MARGIN); else every ray is cast.
    windows = cull and n_rays > 1 and bool(np.all(np.isfinite(angles))) \
        and bool(np.all(angles[1:] > angles[:-1]))

    t = headings[:, None] + angles
    cos_t, sin_t = np.cos(t).ravel(), np.sin(t).ravel()
    flat = best.ravel()
    is_edge = shape < n_edges

    el, ek = laser[is_edge], shape[is_edge]
    e = edges[ek]
    ox, oy, hd = origins[el, 0], origins[el, 1], headings[el]
    px, py = e[:, 0] - ox, e[:, 1] - oy
    ex, ey = e[:, 2] - e[:, 0], e[:, 3] - e[:, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        ee = ex * ex + ey * ey
        u = np.clip(-(px * ex + py * ey) / np.where(ee > 0.0, ee, 1.0), 0.0, 1.0)
        fa, fb = np.arctan2(py, px), np.arctan2(py + ey, px + ex)
        delta = np.remainder(fb - fa + np.pi, 2 * np.pi) - np.pi
        ok = (ee <= (2 * _WINDOW_MAX_REACH) ** 2) & (np.abs(hd) < 1e6) \
            & (np.hypot(px + u * ex, py + u * ey) >= _WINDOW_CLEARANCE)
    first, stop = _ray_windows(fa + delta / 2 - hd, np.abs(delta) / 2 + _WINDOW_MARGIN, ok,
                               angles, windows)
    num = px * ey - py * ex
    pair, ray, count = _expand(first, stop)
    cell = el[pair] * n_rays + ray
    for p, c in _pair_blocks(pair, cell, count):
        # Same elementwise arithmetic as cast_geometry, one element per (laser, edge, ray).
        dx, dy = cos_t[c], sin_t[c]
        qx, qy, wx, wy = px[p], py[p], ex[p], ey[p]
        den = dx * wy - dy * wx
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = num[p] / den
            s = (qx * dy - qy * dx) / den
        hit = (np.abs(den) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (dist >= 0.0)
        np.minimum.at(flat, c, np.where(hit, dist, np.inf))

    cl, ck = laser[~is_edge], shape[~is_edge] - n_edges
    ci = circles[ck]
    cx, cy, r = ci[:, 0] - origins[cl, 0], ci[:, 1] - origins[cl, 1], ci[:, 2]
    hd = headings[cl]
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.hypot(cx, cy)
        ok = (np.abs(r) <= _WINDOW_MAX_REACH) & (np.abs(hd) < 1e6) \
            & (d - np.abs(r) >= _WINDOW_CLEARANCE)
        half = np.arcsin(np.minimum(np.abs(r) / np.where(d > 0.0, d, 1.0), 1.0))
    first, stop = _ray_windows(np.arctan2(cy, cx) - hd, half + _WINDOW_MARGIN, ok, angles,
                               windows)
    q = cx * cx + cy * cy - r * r
    pair, ray, count = _expand(first, stop)
    cell = cl[pair] * n_rays + ray
    for p, c in _pair_blocks(pair, cell, count):
        dx, dy = cos_t[c], sin_t[c]
        b = dx * cx[p] + dy * cy[p]
        disc = b * b - q[p]
        root = np.sqrt(np.maximum(disc, 0.0))
        near = b - root
        dist = np.where(near >= 0.0, near, b + root)
        hit = (disc >= 0.0) & (dist >= 0.0)
        np.minimum.at(flat, c, np.where(hit, dist, np.inf))
    best = np.where(best <= max_range, best, np.inf)

    # min() over a different set or order of shapes can only differ in the sign of a zero
    # range (two shapes through the origin): those lasers are cast again the reference way.
    for i in np.flatnonzero((best == 0.0).any(axis=1)):
        if own[i] >= 0:
            ke, kc = shape_owner[:n_edges] != own[i], shape_owner[n_edges:] != own[i]
        else:
            ke, kc = slice(None), slice(None)
        best[i] = cast_geometry(origins[i], float(headings[i]), angles, max_range, edges[ke],
                                circles[kc])
    return best


def add_noise(ranges: np.ndarray, sigma: float, rng) -> np.ndarray:
    """Ranges with Gaussian noise of std `sigma` on every hit (misses stay inf)."""
    return with_noise(ranges, rng.standard_normal(len(ranges)) * sigma)


def with_noise(ranges: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """`ranges` plus `noise` (m, same shape) on every hit, at least 0; misses stay inf."""
    return np.where(np.isfinite(ranges), np.maximum(ranges + noise, 0.0), np.inf)


def cut_unsettled(ranges: np.ndarray, low: np.ndarray, line_range: float) -> np.ndarray:
    """Which noisy scans (rows of `ranges`), cast only up to a cut radius, might give other
    lines than their full casts; the others give the same lines, bit for bit.

    Rays that hit nothing within the cut are inf in `ranges`, and `low` is each ray's least
    noisy range were it hit beyond the cut (the cut plus its noise: rounding is monotonic).
    `extract_lines_many` reads only a scan's points (within `line_range`) and the rays
    strictly between its first and last point, so only such far rays can matter.
    """
    far = np.isinf(ranges)
    point = ranges <= line_range
    span = np.logical_or.accumulate(point, axis=1)
    span &= np.logical_or.accumulate(point[:, ::-1], axis=1)[:, ::-1]
    span |= low <= line_range
    return (far & span).any(axis=1)


_TRIG_CACHE: dict[tuple, np.ndarray] = {}
_TRIG_CACHE_SIZE = 16
#: Pieces of more points than this are split with numpy, shorter ones in plain floats.
_NUMPY_SPLIT = 40
#: From this many clusters on, their first splits are computed together.
_VECTOR_SPLIT = 8


def _scan_trig(angles: np.ndarray) -> np.ndarray:
    """(n, 2) array of `np.cos(angles)`, `np.sin(angles)`, cached per distinct bearing array."""
    if not angles.flags.c_contiguous:
        return np.column_stack((np.cos(angles), np.sin(angles)))
    key = (angles.shape, angles.tobytes())
    hit = _TRIG_CACHE.get(key)
    if hit is None:
        if len(_TRIG_CACHE) >= _TRIG_CACHE_SIZE:
            _TRIG_CACHE.clear()
        hit = np.column_stack((np.cos(angles), np.sin(angles)))
        hit.flags.writeable = False
        _TRIG_CACHE[key] = hit
    return hit


def _split_cluster(px: list, py: list, pts: np.ndarray, lo: int, hi: int, threshold: float,
                   out: list) -> None:
    """`_split` of points lo..hi, with the points as float lists `px`, `py` (and `pts`, for
    long pieces, where numpy is quicker); the arithmetic, and so the pieces, are the same."""
    stack = [(lo, hi)]
    while stack:
        i, j = stack.pop()
        if j - i + 1 < MIN_POINTS:
            continue
        ax, ay = px[i], py[i]
        ex, ey = px[j] - ax, py[j] - ay
        norm = math.hypot(ex, ey)
        if norm < 1e-9:
            continue
        if j - i > _NUMPY_SPLIT:
            dist = np.abs((pts[i + 1:j, 0] - ax) * ey - (pts[i + 1:j, 1] - ay) * ex) / norm
            k = int(dist.argmax())
            far = float(dist[k])
        else:
            dist = [abs((u - ax) * ey - (v - ay) * ex) / norm
                    for u, v in zip(px[i + 1:j], py[i + 1:j])]
            far = max(dist)
            k = dist.index(far)       # the first maximum, as argmax
        if far > threshold:
            k += i + 1
            stack.append((k, j))
            stack.append((i, k))
        else:
            out.append((i, j))


def _split_clusters(px: list, py: list, pts: np.ndarray, clusters: list, threshold: float,
                    out: list) -> None:
    """`_split_cluster` of each cluster (lo, hi) in turn; with many clusters, their first
    end-point fits run in one numpy pass (the same arithmetic, so the same splits)."""
    if len(clusters) < _VECTOR_SPLIT:
        for lo, hi in clusters:
            _split_cluster(px, py, pts, lo, hi, threshold, out)
        return
    norms = [math.hypot(px[j] - px[i], py[j] - py[i]) for i, j in clusters]
    # A cluster whose ends coincide gives no piece (as in _split_cluster).
    clusters = [c for c, norm in zip(clusters, norms) if norm >= 1e-9]
    norms = [norm for norm in norms if norm >= 1e-9]
    if not clusters:
        return
    lo = np.array([c[0] for c in clusters])
    hi = np.array([c[1] for c in clusters])
    count = hi - lo - 1
    offset = np.cumsum(count) - count
    pos = np.arange(int(count.sum())) + np.repeat(lo + 1 - offset, count)
    a, b = pts[lo], pts[hi]
    e = np.repeat(b - a, count, axis=0)
    rel = pts[pos] - np.repeat(a, count, axis=0)
    dist = np.abs(rel[:, 0] * e[:, 1] - rel[:, 1] * e[:, 0])
    dist /= np.repeat(norms, count)
    far = np.maximum.reduceat(dist, offset)
    hits = np.flatnonzero(dist == np.repeat(far, count))
    split = (hits[np.searchsorted(hits, offset)] - offset + lo + 1).tolist()
    for (i, j), f, k in zip(clusters, far.tolist(), split):
        if f > threshold:
            _split_cluster(px, py, pts, i, k, threshold, out)
            _split_cluster(px, py, pts, k, j, threshold, out)
        else:
            out.append((i, j))


class _Piece:
    """A candidate line of `extract_lines`: its points and the fit `_Segment` gives them."""

    __slots__ = ("uid", "lo", "hi", "pos", "n", "first", "last", "fit", "t0", "t1", "ends")

    def __init__(self, uid: int, lo: int, hi: int, pos, ray: list, fit, t0: float,
                 t1: float) -> None:
        # Points lo..hi of the kept points if `pos` is None, else those of sorted `pos`.
        self.uid, self.lo, self.hi, self.pos = uid, lo, hi, pos
        self.n = hi - lo + 1 if pos is None else len(pos)
        self.first, self.last = ray[lo], ray[hi]
        self.fit, self.t0, self.t1 = fit, t0, t1
        cx, cy, dx, dy = fit
        self.ends = ((cx + t0 * dx, cy + t0 * dy), (cx + t1 * dx, cy + t1 * dy))


def _fit_centred(p: np.ndarray) -> tuple[tuple[float, float, float, float], np.ndarray]:
    """The `_fit` of points `p` (same numpy reductions, so the same bits) and `p` centred."""
    c = np.add.reduce(p, axis=0) / len(p)        # what ndarray.mean computes
    d = p - c
    d0, d1 = d[:, 0], d[:, 1]
    theta = 0.5 * math.atan2(2.0 * float(d0.dot(d1)), float(d0.dot(d0)) - float(d1.dot(d1)))
    return (float(c[0]), float(c[1]), math.cos(theta), math.sin(theta)), d


def _extent(d: np.ndarray, dx: float, dy: float) -> tuple[float, float]:
    """Least and greatest position along (dx, dy) of centred points `d`, as `_Segment`."""
    t = d[:, 0] * dx + d[:, 1] * dy
    return float(t.min()), float(t.max())


def _fit_pieces(pts: np.ndarray, pieces: list, ray: list) -> list[_Piece]:
    """`_Segment`'s fit and extent of each contiguous run (lo, hi) of `pts`.

    Only the reductions whose rounding depends on the summation order (the centroid sums and
    the BLAS dot products) run piece by piece, exactly as `_fit` calls them; the elementwise
    work runs on all pieces' points at once.
    """
    count = np.array([j - i + 1 for i, j in pieces])
    sums = np.array([np.add.reduce(pts[i:j + 1], axis=0) for i, j in pieces])
    centres = sums / count[:, None]                    # ndarray.mean: the sum over the count
    offset = np.cumsum(count) - count
    first = np.array([i for i, _ in pieces])
    d = pts[np.arange(int(count.sum())) + np.repeat(first - offset, count)]
    d -= np.repeat(centres, count, axis=0)
    fits = []
    for (cx, cy), o, m in zip(centres.tolist(), offset.tolist(), count.tolist()):
        d0, d1 = d[o:o + m, 0], d[o:o + m, 1]
        theta = 0.5 * math.atan2(2.0 * float(d0.dot(d1)),
                                 float(d0.dot(d0)) - float(d1.dot(d1)))
        fits.append((cx, cy, math.cos(theta), math.sin(theta)))
    w = np.repeat(np.array([f[2:] for f in fits]), count, axis=0)
    t = d[:, 0] * w[:, 0]
    t += d[:, 1] * w[:, 1]
    lows = np.minimum.reduceat(t, offset).tolist()
    highs = np.maximum.reduceat(t, offset).tolist()
    out = []
    for k, (i, j) in enumerate(pieces):
        t0, t1 = lows[k], highs[k]
        if t0 == 0.0 or t1 == 0.0:     # +-0 ties: let min/max pick the sign as _Segment does
            o = offset[k]
            t0, t1 = _extent(d[o:o + j - i + 1], fits[k][2], fits[k][3])
        out.append(_Piece(k, i, j, None, ray, fits[k], t0, t1))
    return out


def _merge_fit(sa: _Piece, sb: _Piece, uid: int, pts: np.ndarray, ray: list,
               threshold: float) -> _Piece | None:
    """The piece of both pieces' points (sorted, once each), or None if its fit's residual
    exceeds `threshold`."""
    a, b = (sa, sb) if sa.lo <= sb.lo else (sb, sa)
    if a.pos is None and b.pos is None and b.lo <= a.hi + 1:
        lo, hi, pos = a.lo, max(a.hi, b.hi), None
        p = pts[lo:hi + 1]
    else:
        pa = np.arange(a.lo, a.hi + 1) if a.pos is None else a.pos
        pb = np.arange(b.lo, b.hi + 1) if b.pos is None else b.pos
        if a.hi < b.lo:
            pos = np.concatenate((pa, pb))
        elif a.hi == b.lo:
            pos = np.concatenate((pa, pb[1:]))
        else:
            pos = np.union1d(pa, pb)
        lo, hi = int(pos[0]), int(pos[-1])
        p = pts[pos]
    fit, d = _fit_centred(p)
    cx, cy, dx, dy = fit
    if float(np.abs(d[:, 0] * dy - d[:, 1] * dx).max()) > threshold:
        return None
    t0, t1 = _extent(d, dx, dy)
    return _Piece(uid, lo, hi, pos, ray, fit, t0, t1)


def _gap_exceeds(sa: _Piece, sb: _Piece, limit: float) -> bool:
    """Whether the closest ends of two pieces are more than `limit` apart, decided with
    np.hypot as the reference does (math.hypot may differ in the last bit, so it screens)."""
    (a0, a1), (b0, b1) = sa.ends, sb.ends
    diffs = ((a0[0] - b0[0], a0[1] - b0[1]), (a0[0] - b1[0], a0[1] - b1[1]),
             (a1[0] - b0[0], a1[1] - b0[1]), (a1[0] - b1[0], a1[1] - b1[1]))
    gap = min([math.hypot(u, v) for u, v in diffs])
    if abs(gap - limit) > 1e-12 * (1.0 + limit):
        return gap > limit
    return min(float(np.hypot(u, v)) for u, v in diffs) > limit


def _occluded(lo: int, hi: int, fit, angles: np.ndarray, ranges: np.ndarray,
              threshold: float) -> bool:
    """Whether every ray strictly between rays `lo` and `hi` hit something in front of the
    line `fit`, i.e. the line is hidden there rather than absent."""
    if hi - lo <= 1:
        return True
    cx, cy, dx, dy = fit
    nx, ny = dy, -dx
    depth = cx * nx + cy * ny
    if depth < 0:
        nx, ny, depth = -nx, -ny, -depth
    between = slice(lo + 1, hi)
    r = ranges[between]
    along = np.cos(angles[between]) * nx + np.sin(angles[between]) * ny
    with np.errstate(divide="ignore", invalid="ignore"):
        line_range = np.where(along > 1e-9, depth / along, np.inf)
    return bool(np.all(np.isfinite(r) & (r < line_range - threshold)))


def _new_line(start, end, angle, distance, length, points) -> Line:
    """`Line(...)`, without the frozen dataclass's six `object.__setattr__` calls."""
    line = _object_new(Line)
    line.__dict__.update(start=start, end=end, angle=angle, distance=distance, length=length,
                         points=points)
    return line


_object_new = object.__new__


def _merge_pieces(segs: list[_Piece], uid: int, pts: np.ndarray, ray: list,
                  angles: np.ndarray, ranges: np.ndarray, threshold: float) -> list[_Piece]:
    """The merge loop of `_extract_lines_reference` on one scan's fitted pieces."""
    cos_merge = math.cos(MERGE_ANGLE)
    # A pair's merge test depends on the two pieces alone, so a pair that failed stays failed
    # when the loop starts over after a merge; the cheap tests go first.
    failed: set[tuple[int, int]] = set()
    merged = True
    while merged and len(segs) > 1:
        merged = False
        for a in range(len(segs)):
            sa = segs[a]
            fa = sa.fit
            for b in range(a + 1, len(segs)):
                sb = segs[b]
                fb = sb.fit
                if abs(fa[2] * fb[2] + fa[3] * fb[3]) < cos_merge:
                    continue
                key = (sa.uid, sb.uid)
                if key in failed:
                    continue
                failed.add(key)
                if _gap_exceeds(sa, sb, MERGE_GAP):
                    continue
                first, second = (sa, sb) if sa.first <= sb.first else (sb, sa)
                gap_lo, gap_hi = first.last, second.first
                if gap_hi - gap_lo > 1 and not np.isfinite(ranges[gap_lo + 1:gap_hi]).all():
                    continue
                both = _merge_fit(sa, sb, uid, pts, ray, threshold)
                uid += 1
                if both is None or not _occluded(gap_lo, gap_hi, both.fit, angles, ranges,
                                                 threshold):
                    continue
                segs[a] = both
                del segs[b]
                merged = True
                break
            if merged:
                break
    return segs


def _lines(segs: list[_Piece]) -> list[Line]:
    """The pieces as Lines, longest first."""
    lines = []
    for seg in segs:
        cx, cy, dx, dy = seg.fit
        if dy < 0 or (dy == 0 and dx < 0):
            dx, dy = -dx, -dy
        lines.append(_new_line(seg.ends[0], seg.ends[1], math.atan2(dx, dy),
                               abs(cx * dy - cy * dx), seg.t1 - seg.t0, seg.n))
    lines.sort(key=lambda ln: -ln.length)
    return lines


def extract_lines(angles, ranges, line_range: float, threshold: float = 0.04) -> list[Line]:
    """Split-and-merge line extraction on the points of a scan within `line_range`.

    Points are clustered by scan order and range jumps, each cluster split recursively
    (iterative end-point fit, `threshold` m), each piece fitted by total least squares, and
    pieces merged while the merged fit stays within `threshold` and the pieces are adjacent
    or separated only by something in front of them (a Flockbot hiding part of the box).
    Returns the lines longest first: bit for bit those of `_extract_lines_reference`.
    """
    return extract_lines_many(angles, np.asarray(ranges, dtype=float).reshape(1, -1),
                              line_range, threshold)[0]


def extract_lines_many(angles, ranges, line_range: float,
                       threshold: float = 0.04) -> list[list[Line]]:
    """`extract_lines` of many scans with the same bearings, row i of `ranges` being scan i.

    The per-point work runs on all the scans' points at once, so a scan costs less than
    alone; the result for each scan is the same, bit for bit. A scan's result depends only on
    its points within `line_range` and the rays strictly between its first and last point
    (`cut_unsettled` relies on this).
    """
    angles = np.asarray(angles, dtype=float)
    ranges = np.asarray(ranges, dtype=float)
    if ranges.ndim != 2:
        raise ValueError(f"ranges must be (scans, rays), not of shape {ranges.shape}")
    out: list[list[Line]] = [[] for _ in range(len(ranges))]
    keep = np.isfinite(ranges)
    keep &= ranges <= line_range
    if len(ranges) == 1:
        scan, idx = None, keep[0].nonzero()[0]
        r = ranges[0][idx]
    else:
        scan, idx = keep.nonzero()
        r = ranges[scan, idx]
    n = len(idx)
    if n < MIN_POINTS:
        return out
    pts = r[:, None] * _scan_trig(angles)[idx]
    # Cluster breaks: a skipped ray, or a step clearly longer than the ray spacing explains,
    # and the start of another scan.
    spacing = abs(float(angles[1] - angles[0])) if len(angles) > 1 else 0.0
    di = idx[1:] - idx[:-1]
    dxy = pts[1:] - pts[:-1]
    step = np.hypot(dxy[:, 0], dxy[:, 1])
    jump = 2.5 * r[1:]
    jump *= spacing
    jump *= di
    np.maximum(max(JUMP, 1.5 * threshold), jump, out=jump)
    brk = (di > 2) | (step > jump)
    if scan is not None:
        brk |= scan[1:] != scan[:-1]
    px, py = pts[:, 0].tolist(), pts[:, 1].tolist()
    clusters = []
    lo = 0
    for hi in brk.nonzero()[0].tolist() + [n - 1]:
        if hi - lo + 1 >= MIN_POINTS:
            clusters.append((lo, hi))
        lo = hi + 1
    pieces: list[tuple[int, int]] = []
    _split_clusters(px, py, pts, clusters, threshold, pieces)
    if not pieces:
        return out
    if scan is None:
        piece_scan = [0] * len(pieces)
    else:
        owner = scan.tolist()
        piece_scan = [owner[i] for i, _ in pieces]
    ray = idx.tolist()
    segs = _fit_pieces(pts, pieces, ray)
    start = 0
    while start < len(segs):
        s = piece_scan[start]
        stop = start + 1
        while stop < len(segs) and piece_scan[stop] == s:
            stop += 1
        # Merged pieces get uids past every fitted piece's.
        out[s] = _lines(_merge_pieces(segs[start:stop], len(segs), pts, ray, angles, ranges[s],
                                      threshold))
        start = stop
    return out


def box_line(lines: list[Line]) -> Line | None:
    """The longest extracted line, taken to be the box, or None when none is long enough."""
    if lines and lines[0].length >= MIN_LENGTH and lines[0].points >= MIN_POINTS:
        return lines[0]
    return None


def fallback_distance(angles, ranges, max_range: float) -> float:
    """Shortest range within FALLBACK_CONE of straight ahead, or `max_range` if none."""
    angles = np.asarray(angles)
    ranges = np.asarray(ranges)
    cone = ranges[np.abs(angles) <= FALLBACK_CONE + 1e-12]
    cone = cone[np.isfinite(cone)]
    return float(cone.min()) if len(cone) else float(max_range)


# ----- reference implementation (for the tests) ----------------------------------------


def _fit(pts: np.ndarray) -> tuple[float, float, float, float]:
    """Total-least-squares line through `pts`: centroid (cx, cy) and unit direction (dx, dy)."""
    c = pts.mean(axis=0)
    d = pts - c
    sxx = float(d[:, 0] @ d[:, 0])
    syy = float(d[:, 1] @ d[:, 1])
    sxy = float(d[:, 0] @ d[:, 1])
    theta = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    return float(c[0]), float(c[1]), math.cos(theta), math.sin(theta)


def _split(pts: np.ndarray, lo: int, hi: int, threshold: float, out: list) -> None:
    """Iterative end-point fit: split [lo, hi] at the point furthest from its chord."""
    stack = [(lo, hi)]
    pieces = []
    while stack:
        i, j = stack.pop()
        if j - i + 1 < MIN_POINTS:
            continue
        a, b = pts[i], pts[j]
        ex, ey = b[0] - a[0], b[1] - a[1]
        norm = math.hypot(ex, ey)
        if norm < 1e-9:
            continue
        seg = pts[i + 1:j]
        if len(seg) == 0:
            pieces.append((i, j))
            continue
        dist = np.abs((seg[:, 0] - a[0]) * ey - (seg[:, 1] - a[1]) * ex) / norm
        k = int(np.argmax(dist))
        if dist[k] > threshold:
            k += i + 1
            # The split point belongs to both halves; push the right half first so pieces
            # come out in scan order.
            stack.append((k, j))
            stack.append((i, k))
        else:
            pieces.append((i, j))
    out.extend(pieces)


class _Segment:
    """A candidate line: the scan rays it is fitted to, and the fit."""

    def __init__(self, rays: np.ndarray, xy: np.ndarray) -> None:
        self.rays = rays
        self.pts = xy[rays]
        self.fit = _fit(self.pts)
        cx, cy, dx, dy = self.fit
        t = (self.pts[:, 0] - cx) * dx + (self.pts[:, 1] - cy) * dy
        off = (self.pts[:, 0] - cx) * dy - (self.pts[:, 1] - cy) * dx
        self.residual = float(np.abs(off).max())
        self.t0, self.t1 = float(t.min()), float(t.max())
        self.ends = np.array([[cx + self.t0 * dx, cy + self.t0 * dy],
                              [cx + self.t1 * dx, cy + self.t1 * dy]])

    @property
    def length(self) -> float:
        return self.t1 - self.t0


def _occluded_between(a: _Segment, b: _Segment, merged: _Segment, angles: np.ndarray,
                      ranges: np.ndarray, threshold: float) -> bool:
    """Whether every ray between `a` and `b` (in scan order) hit something in front of the
    merged line, i.e. the line is hidden there rather than absent."""
    return _occluded(int(a.rays[-1]), int(b.rays[0]), merged.fit, angles, ranges, threshold)


def _extract_lines_reference(angles, ranges, line_range: float,
                             threshold: float = 0.04) -> list[Line]:
    """Split-and-merge line extraction on the points of a scan within `line_range`.

    Points are clustered by scan order and range jumps, each cluster split recursively
    (iterative end-point fit, `threshold` m), each piece fitted by total least squares, and
    pieces merged while the merged fit stays within `threshold` and the pieces are adjacent
    or separated only by something in front of them (a Flockbot hiding part of the box).
    Returns the lines longest first. The original implementation, which `extract_lines`
    reproduces bit for bit; kept for the tests.
    """
    angles = np.asarray(angles, dtype=float)
    ranges = np.asarray(ranges, dtype=float)
    keep = np.isfinite(ranges) & (ranges <= line_range)
    if int(keep.sum()) < MIN_POINTS:
        return []
    xy = np.column_stack((np.where(keep, ranges, 0.0) * np.cos(angles),
                          np.where(keep, ranges, 0.0) * np.sin(angles)))
    idx = np.flatnonzero(keep)
    pts = xy[idx]
    # Cluster breaks: a skipped ray, or a step clearly longer than the ray spacing explains.
    spacing = abs(float(angles[1] - angles[0])) if len(angles) > 1 else 0.0
    step = np.hypot(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    jump = np.maximum(max(JUMP, 1.5 * threshold),
                      2.5 * ranges[idx[1:]] * spacing * np.diff(idx))
    breaks = np.flatnonzero((np.diff(idx) > 2) | (step > jump)) + 1
    bounds = np.concatenate(([0], breaks, [len(pts)]))
    pieces: list[tuple[int, int]] = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        _split(pts, int(lo), int(hi) - 1, threshold, pieces)
    segs = [_Segment(idx[i:j + 1], xy) for i, j in pieces]
    cos_merge = math.cos(MERGE_ANGLE)
    merged = True
    while merged and len(segs) > 1:
        merged = False
        for a in range(len(segs)):
            for b in range(a + 1, len(segs)):
                sa, sb = segs[a], segs[b]
                if abs(sa.fit[2] * sb.fit[2] + sa.fit[3] * sb.fit[3]) < cos_merge:
                    continue
                gap = min(float(np.hypot(*(p - q))) for p in sa.ends for q in sb.ends)
                if gap > MERGE_GAP:
                    continue
                both = _Segment(np.union1d(sa.rays, sb.rays), xy)
                if both.residual > threshold:
                    continue
                first, second = (sa, sb) if sa.rays[0] <= sb.rays[0] else (sb, sa)
                if not _occluded_between(first, second, both, angles, ranges, threshold):
                    continue
                segs[a] = both
                del segs[b]
                merged = True
                break
            if merged:
                break
    lines = []
    for seg in segs:
        cx, cy, dx, dy = seg.fit
        if dy < 0 or (dy == 0 and dx < 0):
            dx, dy = -dx, -dy
        start, end = seg.ends
        lines.append(Line(
            start=(float(start[0]), float(start[1])),
            end=(float(end[0]), float(end[1])),
            angle=math.atan2(dx, dy),
            distance=abs(cx * dy - cy * dx),
            length=seg.length,
            points=len(seg.rays),
        ))
    lines.sort(key=lambda ln: -ln.length)
    return lines
