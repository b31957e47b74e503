"""The fast laser code against its references, bit for bit: `extract_lines` against
`_extract_lines_reference`, and `cast_many` against `cast_geometry` per laser."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hitab_cli.errors import WorldError
from hitab_cli.worlds import AgentSlot, make_world
from hitab_cli.worlds.boxpush import laser, sim

TEAM = [AgentSlot("left", "Flockbot", "left"), AgentSlot("right", "Flockbot", "right"),
        AgentSlot("pioneer", "Pioneer", "middle")]


def bits(lines: list[laser.Line]) -> list[tuple]:
    """Every field of every line as exact bytes (so -0.0 != 0.0), with the field types."""
    out = []
    for ln in lines:
        floats = (*ln.start, *ln.end, ln.angle, ln.distance, ln.length)
        assert all(type(v) is float for v in floats) and type(ln.points) is int
        assert type(ln.start) is tuple and type(ln.end) is tuple
        out.append((b"".join(struct.pack("<d", v) for v in floats), ln.points))
    return out


def same_lines(angles, ranges, line_range, threshold=0.04) -> list[laser.Line]:
    """Extract lines both ways, assert bit-identical results, return them."""
    angles_copy, ranges_copy = np.array(angles, copy=True), np.array(ranges, copy=True)
    new = laser.extract_lines(angles, ranges, line_range, threshold)
    ref = laser._extract_lines_reference(angles, ranges, line_range, threshold)
    assert bits(new) == bits(ref)
    assert np.array_equal(angles_copy, angles) and np.array_equal(ranges_copy, ranges)
    return new


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def box_edges(cx, cy, length, depth, angle):
    """The four edges of a length x depth rectangle centred at (cx, cy), turned by angle."""
    c, s = math.cos(angle), math.sin(angle)
    corners = [(cx + c * x - s * y, cy + s * x + c * y)
               for x, y in ((-length / 2, -depth / 2), (length / 2, -depth / 2),
                            (length / 2, depth / 2), (-length / 2, depth / 2))]
    return [(*a, *b) for a, b in zip(corners, corners[1:] + corners[:1])]


def random_scene(rng, n_boxes, n_circles, spread=3.0):
    """Random boxes and circles around the origin (sensor frame, x ahead)."""
    edges, circles = [], []
    for _ in range(n_boxes):
        edges += box_edges(rng.uniform(0.2, spread), rng.uniform(-spread, spread),
                           rng.uniform(0.1, 2.0), rng.uniform(0.05, 0.5), rng.uniform(0, math.pi))
    for _ in range(n_circles):
        circles.append((rng.uniform(0.2, spread), rng.uniform(-spread, spread),
                        rng.uniform(0.03, 0.3)))
    return np.array(edges, dtype=float).reshape(-1, 4), np.array(circles).reshape(-1, 3)


# ----- extract_lines ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def world_scans():
    """Scans of the box-pushing world: a few seeds, every few ticks of a push in which the
    Pioneer closes in to a metre behind the box and the Flockbots push it."""
    world = make_world("boxpush", TEAM, {})
    scans = []
    for seed in range(3):
        world.reset(seed)
        for tick in range(200):
            near = world.read("pioneer", "laser.distance") < 0.96
            world.act("pioneer", "stop" if near else "drive", {} if near else {"speed": 0.5})
            for f in ("left", "right"):
                world.act(f, "drive", {"speed": 0.4})
            if tick % 4 == 0:
                scan = world.scan("pioneer")
                scans.append((scan["angles"], scan["ranges"], world.params))
            world.tick()
            if world.finished():
                break
    return scans


def test_world_scans_extract_identically(world_scans):
    found = 0
    for angles, ranges, p in world_scans:
        for line_range in (p["laser.line_range"], 8.0):
            lines = same_lines(angles, ranges, line_range, max(0.03, 4.0 * p["laser.noise"]))
            found += len(lines)
    assert found > len(world_scans)


@pytest.mark.parametrize("seed", range(6))
def test_random_scenes_extract_identically(seed):
    rng = np.random.default_rng(seed)
    for _ in range(60):
        n = int(rng.choice([181, 181, 91, 361, 17, 5]))
        angles = laser.ray_angles(n)
        edges, circles = random_scene(rng, int(rng.integers(0, 6)), int(rng.integers(0, 5)))
        ranges = laser.cast_geometry((0.0, 0.0), float(rng.uniform(-0.1, 0.1)), angles,
                                     8.0, edges, circles)
        sigma = float(rng.choice([0.0, 0.002, 0.01, 0.03]))
        if sigma:
            ranges = laser.add_noise(ranges, sigma, rng)
        if rng.random() < 0.3:                   # dropouts
            ranges = np.where(rng.random(n) < 0.1, np.inf, ranges)
        if rng.random() < 0.3:                   # millimetre ranges: ties and exact collinearity
            ranges = np.round(ranges, 3)
        line_range = float(rng.choice([0.8, 1.8, 3.0, 8.0, np.inf]))
        same_lines(angles, ranges, line_range, float(rng.uniform(0.01, 0.12)))


def pusher_scene(angle_deg, distance, pushers, length=1.5):
    """A box face `distance` ahead, tilted by `angle_deg`, with Flockbots in front of it."""
    th = math.radians(angle_deg)
    d = np.array([math.sin(th), math.cos(th)])
    n = np.array([math.cos(th), -math.sin(th)])
    c = np.array([distance, 0.0])
    r_end, l_end = c - d * length / 2, c + d * length / 2
    corners = [r_end, l_end, l_end + n * 0.2, r_end + n * 0.2]
    edges = [(*a, *b) for a, b in zip(corners, corners[1:] + corners[:1])]
    circles = [(*(c + along * d - n * 0.09), 0.089) for along in pushers]
    return np.array(edges), np.array(circles).reshape(-1, 3)


def test_occluded_merges_extract_identically():
    # Pushers in front of the face split it into pieces that merge across the occlusion
    # (the non-adjacent union path); random noise varies which merges pass.
    rng = np.random.default_rng(7)
    angles = laser.ray_angles(181)
    merged = 0
    for k in range(150):
        pushers = tuple(rng.uniform(-0.7, 0.7, int(rng.integers(1, 4))))
        edges, circles = pusher_scene(rng.uniform(-25, 25), rng.uniform(0.6, 1.5), pushers)
        ranges = laser.cast_geometry((0.0, 0.0), 0.0, angles, 8.0, edges, circles)
        if k % 2:
            ranges = laser.add_noise(ranges, float(rng.uniform(0.0, 0.02)), rng)
        lines = same_lines(angles, ranges, 1.8, float(rng.uniform(0.02, 0.06)))
        merged += bool(lines) and lines[0].length > 1.2
    assert merged > 30


def test_degenerate_scans_extract_identically():
    angles = laser.ray_angles(181)
    inf = np.full(181, np.inf)
    assert same_lines(angles, inf, 1.8) == []
    few = inf.copy()
    few[50:54] = 1.0
    assert same_lines(angles, few, 1.8) == []
    few[54] = 1.0                                      # exactly MIN_POINTS
    same_lines(angles, few, 1.8)
    spaced = inf.copy()
    spaced[::3] = 1.0                                 # every cluster broken by skipped rays
    same_lines(angles, spaced, 1.8)
    zeros = np.zeros(181)                             # all points at the origin
    assert same_lines(angles, zeros, 1.8) == []
    part = inf.copy()
    part[20:80] = 0.0
    part[80:140] = 1.0
    same_lines(angles, part, 1.8)
    flat = 1.0 / np.cos(angles)                        # a wall exactly 1 m ahead
    same_lines(angles, np.where(np.abs(angles) < 1.2, flat, np.inf), 8.0)
    same_lines(angles, np.ones(181), 8.0)              # an arc round the sensor
    same_lines(angles, np.linspace(0.5, 2.0, 181), np.inf)
    same_lines(angles, np.where(np.arange(181) % 2, 1.0, 1.5), 8.0)   # zigzag
    for n in (1, 2, 3, 5, 6):
        same_lines(laser.ray_angles(n), np.ones(n), 8.0)


def test_bearing_layouts_extract_identically():
    rng = np.random.default_rng(3)
    edges, circles = random_scene(rng, 4, 3, spread=2.0)
    angles = laser.ray_angles(361)
    ranges = laser.add_noise(laser.cast_geometry((0, 0), 0.0, angles, 8.0, edges, circles),
                             0.01, rng)
    same_lines(angles, ranges, 3.0)
    same_lines(angles[::2], ranges[::2], 3.0)          # strided views: no trig cache
    same_lines(list(angles), list(ranges), 3.0)        # plain lists
    same_lines(angles[::-1].copy(), ranges[::-1].copy(), 3.0)   # left to right
    before = laser.extract_lines(angles, ranges, 3.0)
    mutated = angles.copy()
    laser.extract_lines(mutated, ranges, 3.0)
    mutated += 0.01                                     # the cache keys on values, not objects
    same_lines(mutated, ranges, 3.0)
    assert bits(laser.extract_lines(angles, ranges, 3.0)) == bits(before)


@pytest.mark.parametrize("line_range", [1.8, 8.0])
def test_many_scans_extract_as_each_alone(world_scans, monkeypatch, line_range):
    clusters = []
    split = laser._split_clusters
    monkeypatch.setattr(laser, "_split_clusters",
                        lambda *a: clusters.append(len(a[3])) or split(*a))
    angles, _, p = world_scans[0]
    threshold = max(0.03, 4.0 * p["laser.noise"])
    rows = np.array([r for _, r, _ in world_scans])
    inf = np.full(len(angles), np.inf)
    few = inf.copy()
    few[:4] = 1.0
    # Empty and nearly empty scans, points at the sensor (a cluster whose ends coincide),
    # and the same scan twice in a row (no join across scans).
    zeros = np.where(np.arange(len(angles)) < 60, 0.0, inf)
    rows = np.vstack((inf, zeros, rows[:5], few, rows[5], rows[5], inf, zeros, rows[6:], few,
                      zeros))
    many = laser.extract_lines_many(angles, rows, line_range, threshold)
    assert len(many) == len(rows)
    for lines, ranges in zip(many, rows):
        assert bits(lines) == bits(
            laser._extract_lines_reference(angles, ranges, line_range, threshold))
    assert clusters[0] >= laser._VECTOR_SPLIT             # the first splits ran together
    assert laser.extract_lines_many(angles, rows[:0], line_range) == []
    assert laser.extract_lines_many(angles, inf[None], line_range) == [[]]
    with pytest.raises(ValueError):
        laser.extract_lines_many(angles, inf, line_range)


scan_33 = st.lists(st.one_of(st.floats(0.0, 2.5, allow_nan=False), st.just(math.inf)),
                   min_size=33, max_size=33)


@settings(max_examples=60, deadline=None)
@given(rows=st.lists(scan_33, min_size=1, max_size=6), threshold=st.floats(0.005, 0.2))
def test_many_arbitrary_scans_extract_as_each_alone(rows, threshold):
    angles = laser.ray_angles(33)
    rows = np.array(rows)
    for lines, ranges in zip(laser.extract_lines_many(angles, rows, 1.8, threshold), rows):
        assert bits(lines) == bits(laser._extract_lines_reference(angles, ranges, 1.8, threshold))


@pytest.mark.parametrize("split", [0, 10**9])
def test_split_in_numpy_or_floats_is_the_same(monkeypatch, split):
    monkeypatch.setattr(laser, "_NUMPY_SPLIT", split)
    rng = np.random.default_rng(11)
    angles = laser.ray_angles(181)
    for _ in range(40):
        edges, circles = random_scene(rng, 3, 2, spread=2.0)
        ranges = laser.add_noise(laser.cast_geometry((0, 0), 0.0, angles, 8.0, edges, circles),
                                 0.01, rng)
        same_lines(angles, ranges, 3.0, 0.04)


def test_lines_are_built_like_the_dataclass_builds_them():
    args = ((0.5, -0.25), (0.5, 0.75), 0.1, 0.49, 1.0, 12)
    fast, slow = laser._new_line(*args), laser.Line(*args)
    assert fast == slow and hash(fast) == hash(slow) and repr(fast) == repr(slow)
    assert vars(fast) == vars(slow)
    assert list(vars(fast)) == [f.name for f in dataclasses.fields(laser.Line)]
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.angle = 0.0


def test_gap_test_agrees_with_np_hypot_at_the_limit():
    # math.hypot and np.hypot can differ in the last bit: near MERGE_GAP it must be np's.
    rng = np.random.default_rng(5)
    limit = laser.MERGE_GAP

    class Ends:
        def __init__(self, ends):
            self.ends = ends

    for _ in range(4000):
        phi = rng.uniform(0, 2 * math.pi)
        gap = limit * (1.0 + float(rng.integers(-4, 5)) * 2.0 ** -52)
        ax, ay = rng.uniform(-2, 2, 2)
        b = (ax + gap * math.cos(phi), ay + gap * math.sin(phi))
        sa = Ends(((ax, ay), (ax - 1.0, ay)))
        sb = Ends((b, (b[0] + 3.0, b[1] + 3.0)))
        ref = min(float(np.hypot(*(np.array(p) - np.array(q))))
                  for p in sa.ends for q in sb.ends) > limit
        assert laser._gap_exceeds(sa, sb, limit) == ref


def test_merged_piece_points_are_the_sorted_union():
    # The union of two pieces' points, in every layout, is what np.union1d gives.
    rng = np.random.default_rng(9)
    pts = np.column_stack((np.linspace(0.5, 1.5, 60), rng.normal(1.0, 1e-3, 60)))
    ray = list(range(0, 120, 2))

    def piece(uid, pos):
        pos = np.asarray(sorted(set(pos)))
        contiguous = len(pos) == pos[-1] - pos[0] + 1
        fit, d = laser._fit_centred(pts[pos])
        t0, t1 = laser._extent(d, fit[2], fit[3])
        return laser._Piece(uid, int(pos[0]), int(pos[-1]), None if contiguous else pos, ray,
                            fit, t0, t1)

    layouts = [(range(0, 10), range(9, 20)), (range(0, 10), range(10, 20)),
               (range(0, 10), range(14, 20)), ([0, 1, 2, 5, 6, 7], range(7, 15)),
               ([0, 1, 2, 5, 6, 7], [7, 9, 11, 12]), ([0, 1, 2, 5, 6, 7], [3, 4, 8, 9, 10]),
               (range(5, 30), range(8, 12)), ([0, 2, 4, 6, 8], range(20, 30))]
    for a, b in layouts:
        sa, sb = piece(0, a), piece(1, b)
        for x, y in ((sa, sb), (sb, sa)):
            both = laser._merge_fit(x, y, 2, pts, ray, threshold=1.0)
            want = np.union1d(list(a), list(b))
            got = np.arange(both.lo, both.hi + 1) if both.pos is None else both.pos
            assert np.array_equal(got, want) and both.n == len(want)
            ref = laser._Segment(want, pts)
            assert both.fit == ref.fit and (both.t0, both.t1) == (ref.t0, ref.t1)
            assert (both.first, both.last) == (ray[want[0]], ray[want[-1]])


ranges_strategy = st.lists(
    st.one_of(st.floats(0.0, 3.0, allow_nan=False), st.just(math.inf),
              st.sampled_from([0.5, 1.0, 1.0000000000000002, 2.0])),
    min_size=1, max_size=240)


@settings(max_examples=300, deadline=None)
@given(values=ranges_strategy, line_range=st.one_of(st.floats(0.2, 4.0), st.just(math.inf)),
       threshold=st.floats(0.001, 0.3))
def test_arbitrary_ranges_extract_identically(values, line_range, threshold):
    angles = laser.ray_angles(len(values))
    same_lines(angles, np.array(values), line_range, threshold)


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), boxes=st.integers(0, 5), circles=st.integers(0, 4),
       noise=st.sampled_from([0.0, 0.001, 0.01, 0.05]), rays=st.sampled_from([181, 45, 720]),
       line_range=st.sampled_from([1.0, 1.8, 8.0]))
def test_generated_scenes_extract_identically(seed, boxes, circles, noise, rays, line_range):
    rng = np.random.default_rng(seed)
    angles = laser.ray_angles(rays)
    edges, circ = random_scene(rng, boxes, circles)
    ranges = laser.cast_geometry((0.0, 0.0), 0.0, angles, 8.0, edges, circ)
    if noise:
        ranges = laser.add_noise(ranges, noise, rng)
    same_lines(angles, ranges, line_range, max(0.03, 4 * noise))


# ----- cast_many --------------------------------------------------------------------------


def reference_many(origins, headings, angles, max_range, edges, circles, owners=None,
                   edge_owners=None, circle_owners=None):
    """cast_geometry per laser, on the geometry that laser sees (not its owner's shapes)."""
    rows = []
    for i, (o, h) in enumerate(zip(origins, headings)):
        ke = np.ones(len(edges), bool)
        kc = np.ones(len(circles), bool)
        if owners is not None and owners[i] >= 0:
            if edge_owners is not None:
                ke = np.asarray(edge_owners) != owners[i]
            if circle_owners is not None:
                kc = np.asarray(circle_owners) != owners[i]
        rows.append(laser.cast_geometry(o, float(h), angles, max_range,
                                        np.asarray(edges).reshape(-1, 4)[ke],
                                        np.asarray(circles).reshape(-1, 3)[kc]))
    return np.array(rows).reshape(len(origins), len(angles))


def assert_many(*args, **kw):
    """cast_many, culled and not, bit for bit as reference_many."""
    ref = reference_many(*args, **kw)
    for cull in (True, False):
        got = laser.cast_many(*args, **kw, cull=cull)
        if not same_bits(got, ref):
            bad = np.argwhere(got.view(np.int64) != ref.view(np.int64))
            raise AssertionError(f"cull={cull}: {len(bad)} rays differ, first {bad[:5]}: "
                                 f"{got[tuple(bad[0])]!r} vs {ref[tuple(bad[0])]!r}")
    return ref


def swarm_field(rng, n, spacing=20.0):
    """n Pioneers in a large field, each with its own box, obstacles and two Flockbots near
    it; returns origins, headings, edges, circles, owners, edge owners, circle owners."""
    side = int(math.ceil(math.sqrt(n)))
    edges, eo, circles, co, origins, heads = [], [], [], [], [], []
    for i in range(n):
        x = (i % side) * spacing + rng.uniform(-1, 1)
        y = (i // side) * spacing + rng.uniform(-1, 1)
        h = rng.uniform(-math.pi, math.pi)
        for e in box_edges(x, y, 0.45, 0.38, h):
            edges.append(e)
            eo.append(i)
        origins.append((x + 0.15 * math.cos(h), y + 0.15 * math.sin(h)))
        heads.append(h)
        for _ in range(4):
            a, d = h + rng.uniform(-1.4, 1.4), rng.uniform(1.0, 6.0)
            for e in box_edges(x + d * math.cos(a), y + d * math.sin(a), rng.uniform(0.2, 1.5),
                               rng.uniform(0.1, 0.4), rng.uniform(0, math.pi)):
                edges.append(e)
                eo.append(-1)
        for _ in range(2):
            a, d = h + rng.uniform(-1.4, 1.4), rng.uniform(0.5, 4.0)
            circles.append((x + d * math.cos(a), y + d * math.sin(a), 0.089))
            co.append(n + len(co))
    return (np.array(origins), np.array(heads), np.array(edges), np.array(circles),
            np.arange(n), np.array(eo), np.array(co))


@pytest.mark.parametrize("n", [1, 7, 40])
def test_cast_many_matches_per_laser_scans_in_a_swarm(n):
    rng = np.random.default_rng(n)
    o, h, edges, circles, owners, eo, co = swarm_field(rng, n)
    o = np.vstack((o, [[1e4, 1e4], [-500.0, 3.0]]))     # lasers with nothing in range
    h = np.append(h, [0.3, -2.0])
    owners = np.append(owners, [-1, 3])
    ref = assert_many(o, h, laser.ray_angles(181), 8.0, edges, circles, owners, eo, co)
    assert np.isfinite(ref[:n]).mean() > 0.2
    assert np.isinf(ref[n:]).all()


@pytest.mark.parametrize("block", [1, 37, 1000])
def test_cast_many_in_small_blocks(monkeypatch, block):
    monkeypatch.setattr(laser, "_CAST_BLOCK", block)
    rng = np.random.default_rng(block)
    o, h, edges, circles, owners, eo, co = swarm_field(rng, 5, spacing=6.0)
    assert_many(o, h, laser.ray_angles(91), 8.0, edges, circles, owners, eo, co)


@pytest.mark.parametrize("brute", [0, 10**9])
def test_cast_many_grid_and_brute_force_culling_agree(monkeypatch, brute):
    monkeypatch.setattr(laser, "_BRUTE_PAIRS", brute)
    rng = np.random.default_rng(2)
    o, h, edges, circles, owners, eo, co = swarm_field(rng, 30, spacing=9.0)
    assert_many(o, h, laser.ray_angles(181), 8.0, edges, circles, owners, eo, co)


def test_cast_many_rays_grazing_endpoints_and_edges():
    angles = laser.ray_angles(181)
    origin, heading = np.array([0.3, -0.2]), 0.4
    t = heading + angles
    edges = []
    # Edges whose endpoints lie exactly on rays (as computed), at several ranges.
    for k in (0, 17, 45, 90, 133, 180):
        for r0, r1 in ((1.0, 2.5), (0.2, 7.9999), (3.0, 8.0), (8.0, 9.0)):
            p0 = origin + r0 * np.array([math.cos(t[k]), math.sin(t[k])])
            q = (k + 7) % 181
            p1 = origin + r1 * np.array([math.cos(t[q]), math.sin(t[q])])
            edges.append((*p0, *p1))
    # Edges along a ray (parallel to it), through the origin, and touching each other.
    d = np.array([math.cos(t[60]), math.sin(t[60])])
    edges.append((*(origin + d), *(origin + 3 * d)))
    edges.append((*(origin - d), *(origin + d)))
    edges.append((*origin, *(origin + np.array([0.0, 1.0]))))
    edges.append((*origin, *(origin + np.array([1.0, 0.0]))))
    circles = [(*(origin + 2.0 * np.array([math.cos(t[30]), math.sin(t[30])])), 0.1),
               (*(origin + np.array([5.0, 5.0])), 0.089)]
    ref = assert_many([origin], [heading], angles, 8.0, np.array(edges), np.array(circles))
    assert (ref == 0.0).any()


def test_cast_many_from_inside_and_on_circles():
    angles = laser.ray_angles(181)
    circles = np.array([(0.0, 0.0, 0.5), (0.05, 0.0, 0.2), (1.0, 0.0, 1.0), (3.0, 3.0, 0.089),
                        (-0.5, 0.0, 0.5)])
    origins = [(0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (3.0, 3.0 - 0.089), (-0.2, 0.1)]
    heads = [0.0, math.pi / 2, -1.0, math.pi, 2.5]
    assert_many(origins, heads, angles, 8.0, np.zeros((0, 4)), circles)
    edges = np.array(box_edges(0.0, 0.0, 0.4, 0.4, 0.3))
    assert_many(origins, heads, angles, 8.0, edges, circles)


def test_cast_many_long_walls_unsorted_bearings_and_infinite_range():
    edges = np.array([(-50.0, 0.0, 50.0, 0.0), (-50.0, 30.0, 50.0, 30.0), (10.0, 1.0, 10.0, 2.0),
                      (0.0, 0.5, 0.0, 0.5)])                                  # a point edge
    circles = np.array([(2.0, 2.0, 0.3), (0.0, 40.0, 25.0)])
    origins = [(0.0, 1.0), (5.0, 15.0), (-30.0, 29.0), (0.0, -1.0)]
    heads = [0.0, math.pi / 2, -math.pi / 2, 7 * math.pi]
    for angles in (laser.ray_angles(181), np.random.default_rng(1).uniform(-4, 4, 50),
                   np.zeros(3), np.array([0.5])):
        for max_range in (8.0, 100.0, np.inf):
            assert_many(origins, heads, angles, max_range, edges, circles)


def test_cast_many_owners_and_empty_inputs():
    angles = laser.ray_angles(31)
    edges = np.array(box_edges(1.0, 0.0, 0.4, 0.3, 0.0) + box_edges(0.0, 0.0, 0.45, 0.38, 0.0))
    eo = [1] * 4 + [2] * 4
    circles = np.array([(0.0, 1.0, 0.089)])
    origins, heads = [(0.15, 0.0), (0.15, 0.0)], [0.0, 0.0]
    both = assert_many(origins, heads, angles, 8.0, edges, circles, [2, -1], eo, [5])
    assert not same_bits(both[0], both[1])            # laser 1 sees the robot laser 0 is on
    assert_many(origins, heads, angles, 8.0, edges, circles)
    assert_many(origins, heads, angles, 8.0, np.zeros((0, 4)), np.zeros((0, 3)))
    assert laser.cast_many(np.zeros((0, 2)), [], angles, 8.0, edges, circles).shape == (0, 31)
    assert laser.cast_many(origins, heads, [], 8.0, edges, circles).shape == (2, 0)
    with pytest.raises(ValueError):
        laser.cast_many(origins, [0.0], angles, 8.0, edges, circles)


def test_cast_many_matches_the_world_scan():
    world = make_world("boxpush", TEAM, {})
    world.reset(4)
    for _ in range(30):
        world.tick()
    # Every robot as a laser at its own pose, not seeing its own shape.
    edges, circles, eo, co, origins, heads, owners = [], [], [], [], [], [], []
    box = laser_edges(world.box_shape)
    edges += box
    eo += [-1] * len(box)
    for robot in world.robots.values():
        shape, body = robot["shape"], robot["body"]
        if hasattr(shape, "radius"):
            circles.append((float(body.position.x), float(body.position.y), shape.radius))
            co.append(robot["group"])
        else:
            mine = laser_edges(shape)
            edges += mine
            eo += [robot["group"]] * len(mine)
        h = body.angle
        origins.append((body.position.x + 0.15 * math.cos(h), body.position.y + 0.15 * math.sin(h)))
        heads.append(h)
        owners.append(robot["group"])
    walls = world._wall_edges
    edges = np.concatenate((walls, np.array(edges)))
    eo = [-1] * len(walls) + eo
    angles = laser.ray_angles(world.params["laser.rays"])
    got = laser.cast_many(origins, heads, angles, world.params["laser.range"], edges,
                          np.array(circles), owners, eo, co)
    for i, robot in enumerate(world.robots.values()):
        e, c = world._geometry(robot["group"])
        ref = laser.cast_geometry(origins[i], heads[i], angles, world.params["laser.range"], e, c)
        assert same_bits(got[i], ref)
    scan = world.scan("pioneer")
    i = list(world.robots).index("pioneer")
    true = laser.cast_geometry(scan["origin"], scan["heading"], angles,
                               world.params["laser.range"], *world._geometry(
                                   world.robots["pioneer"]["group"]))
    assert same_bits(got[i], true)


def laser_edges(shape):
    """A pymunk Poly's edges in world coordinates."""
    body = shape.body
    v = [tuple(body.local_to_world(p)) for p in shape.get_vertices()]
    return [(a[0], a[1], b[0], b[1]) for a, b in zip(v, v[1:] + v[:1])]


@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), lasers=st.integers(1, 6), boxes=st.integers(0, 6),
       circles=st.integers(0, 4), max_range=st.sampled_from([1.0, 3.0, 8.0]),
       rays=st.sampled_from([181, 7, 64]))
def test_generated_fields_cast_identically(seed, lasers, boxes, circles, max_range, rays):
    rng = np.random.default_rng(seed)
    edges, circ = random_scene(rng, boxes, circles, spread=4.0)
    origins = rng.uniform(-1.0, 4.0, (lasers, 2))
    if lasers > 2 and len(edges):
        origins[0] = edges[0, :2]                          # a laser on a vertex
        origins[1] = (edges[1, :2] + edges[1, 2:]) / 2     # and one on an edge
    if lasers > 3 and len(circ):
        origins[2] = circ[0, :2]                           # and one inside a circle
    heads = rng.uniform(-4.0, 4.0, lasers)
    owners = rng.integers(-1, 3, lasers)
    eo = rng.integers(-1, 3, len(edges))
    co = rng.integers(-1, 3, len(circ))
    assert_many(origins, heads, laser.ray_angles(rays), max_range, edges, circ, owners, eo, co)


# ----- scans cast to a cut radius ---------------------------------------------------------


def test_cut_unsettled_marks_far_rays_that_could_matter():
    inf = np.inf
    ranges = np.array([[inf, 1.0, 1.1, inf, 1.2, inf],      # a far ray between points
                       [inf, 1.0, 1.1, 1.2, inf, inf],      # far rays outside the points
                       [inf, 2.5, 1.1, 1.2, 1.3, inf],      # a point beyond line_range
                       [inf, inf, inf, inf, inf, inf],      # no points at all
                       [inf, 1.0, 1.1, 1.2, inf, inf]])     # as row 1, but noise could ...
    low = np.full(ranges.shape, 2.3)
    low[4, 5] = 1.7                                         # ... bring a far ray in
    assert laser.cut_unsettled(ranges, low, 1.8).tolist() == [True, False, False, False, True]


def settled_lines_match(angles, origin, heading, edges, circles, cut, line_range, noise,
                        threshold):
    """Extract lines from a scan cast to `cut` and from its full cast, assert they are the
    same unless `cut_unsettled` says they might differ; returns whether it did."""
    full = laser.with_noise(laser.cast_geometry(origin, heading, angles, 8.0, edges, circles),
                            noise)
    near = laser.with_noise(laser.cast_many([origin], [heading], angles, cut, edges, circles),
                            noise[None])
    unsettled = bool(laser.cut_unsettled(near, cut + noise[None], line_range)[0])
    if not unsettled:
        assert bits(laser.extract_lines_many(angles, near, line_range, threshold)[0]) == bits(
            laser._extract_lines_reference(angles, full, line_range, threshold))
    return unsettled


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), boxes=st.integers(0, 6), circles=st.integers(0, 5),
       sigma=st.sampled_from([0.0, 0.01, 0.05, 0.3]), margin=st.sampled_from([0.0, 0.05, 0.5]),
       line_range=st.sampled_from([1.0, 1.8, 3.0]))
def test_scans_cast_to_a_cut_give_the_full_scans_lines_unless_unsettled(
        seed, boxes, circles, sigma, margin, line_range):
    rng = np.random.default_rng(seed)
    angles = laser.ray_angles(181)
    edges, circ = random_scene(rng, boxes, circles, spread=4.0)
    noise = rng.standard_normal(181) * sigma
    settled_lines_match(angles, (0.0, 0.0), float(rng.uniform(-0.2, 0.2)), edges, circ,
                        line_range + margin, line_range, noise, max(0.03, 4 * sigma))


def test_scans_cast_to_a_cut_across_occlusions():
    # Box faces hidden in part by pushers, the far rays just past the cut: pieces merge across
    # the occlusion, whose rays the merge tests read.
    rng = np.random.default_rng(17)
    angles = laser.ray_angles(181)
    unsettled = 0
    for _ in range(150):
        pushers = tuple(rng.uniform(-0.7, 0.7, int(rng.integers(1, 4))))
        edges, circles = pusher_scene(rng.uniform(-25, 25), rng.uniform(0.6, 1.5), pushers)
        noise = rng.standard_normal(181) * float(rng.uniform(0.0, 0.02))
        cut = float(rng.uniform(0.5, 2.0))
        unsettled += settled_lines_match(angles, (0.0, 0.0), 0.0, edges, circles, cut, 1.8,
                                         noise, 0.04)
    assert 10 < unsettled < 140


def swarm_pair(squads: int, **params):
    """The same box-pushing world of `squads` squads, batched and on the reference path."""
    slots = []
    for s in range(1, squads + 1):
        slots += [AgentSlot(f"l{s}", "Flockbot", "left", s),
                  AgentSlot(f"r{s}", "Flockbot", "right", s),
                  AgentSlot(f"p{s}", "Pioneer", "middle", s)]
    worlds = []
    for batched in (True, False):
        world = make_world("boxpush", slots, {"squads": squads, **params})
        world.batched = batched
        world.reset(3)
        worlds.append(world)
    return worlds


def push_tick(world) -> None:
    """The hand-coded squads: Pioneers close in to about a metre behind the box, Flockbots
    push; then one world tick."""
    for rid, robot in world.robots.items():
        if robot["slot"].kind == "Pioneer":
            near = world.read(rid, "laser.distance") < 0.96
            world.act(rid, "stop" if near else "drive", {} if near else {"speed": 0.5})
        else:
            world.act(rid, "drive", {"speed": 0.4})
    world.tick()


def assert_same_features(fast, ref) -> int:
    """Every Pioneer's scan features, bit for bit; returns the number without a box line."""
    lineless = 0
    for rid in fast._pioneers:
        a, b = fast.scan(rid), ref.scan(rid)
        assert repr((a["distance"], a["box_angle"])) == repr((b["distance"], b["box_angle"]))
        assert bits([a["line"]] if a["line"] else []) == bits([b["line"]] if b["line"] else [])
        lineless += b["line"] is None
    return lineless


def assert_same_ranges(fast, ref) -> None:
    for rid in fast._pioneers:
        assert same_bits(fast.scan(rid)["ranges"], ref.scan(rid)["ranges"])


@pytest.mark.parametrize("params, patch", [
    ({}, {}),
    ({}, {"CUT_MARGIN": -1.2}),                         # the cut inside line_range
    ({"laser.noise": 0.2}, {"CUT_MARGIN": 0.0, "CUT_SIGMAS": 0.0}),   # noise past the cut
])
def test_batched_scans_cast_to_a_cut_equal_the_reference(monkeypatch, params, patch):
    for name, value in patch.items():
        monkeypatch.setattr(sim, name, value)
    unsettled = []
    check = laser.cut_unsettled
    monkeypatch.setattr(laser, "cut_unsettled",
                        lambda *a: unsettled.append(int(check(*a).sum())) or check(*a))
    fast, ref = swarm_pair(5, **params)
    lineless = []
    for tick in range(60):
        if tick % 3 == 0:
            lineless.append(assert_same_features(fast, ref))   # before the ranges are read
            assert_same_ranges(fast, ref)
        push_tick(fast)
        push_tick(ref)
    assert fast.truth() == ref.truth()
    assert lineless[0] > 0 and lineless[-1] < 5        # both the fallback and box lines
    if patch:
        assert sum(unsettled) > 20                      # scans cast again in full
    else:
        assert sum(unsettled) < len(unsettled) / 10     # of 5 scans a tick, rarely one


def test_a_cut_that_ignored_unsettled_scans_would_be_caught(monkeypatch):
    # The comparison above can fail: with the unsettled scans taken as settled, a cut inside
    # line_range gives other features than the reference's.
    def all_settled(ranges, low, line_range):
        return np.zeros(len(ranges), dtype=bool)

    monkeypatch.setattr(sim, "CUT_MARGIN", -1.2)
    monkeypatch.setattr(laser, "cut_unsettled", all_settled)
    fast, ref = swarm_pair(3)
    for _ in range(30):
        push_tick(fast)
        push_tick(ref)
    with pytest.raises(AssertionError):
        assert_same_features(fast, ref)


def test_a_tick_casts_in_full_only_the_scans_without_a_box_line(monkeypatch):
    fast, _ = swarm_pair(6)
    for _ in range(40):
        push_tick(fast)
    from hitab_cli.worlds.boxpush import kernels

    casts = []
    cast = kernels.cast_many
    monkeypatch.setattr(kernels, "cast_many",
                        lambda o, h, a, r, *rest, **kw: casts.append((len(o), r))
                        or cast(o, h, a, r, *rest, **kw))
    p = fast.params
    full = p["laser.range"]
    scans = {rid: fast.scan(rid) for rid in fast._pioneers}
    lined = [rid for rid, scan in scans.items() if scan["line"] is not None]
    cut = p["laser.line_range"] + sim.CUT_MARGIN + sim.CUT_SIGMAS * p["laser.noise"]
    assert casts[0] == (6, cut) and cut < full
    assert sum(n for n, r in casts if r == full) == 6 - len(lined)
    assert len(lined) >= 4
    casts.clear()
    scan = scans[lined[0]]
    assert "ranges" in scan and len(scan) == 7 and not casts
    ranges = scan["ranges"]
    assert casts == [(1, full)] and np.isfinite(ranges).sum() > 100
    assert dict(scan)["ranges"] is ranges and casts == [(1, full)]    # cast once
    # Ranges first read a tick later are this tick's all the same.
    later = scans[lined[1]]
    group = fast.robots[lined[1]]["group"]
    want = laser.with_noise(laser.cast_geometry(later["origin"], later["heading"],
                                                later["angles"], full, *fast._geometry(group)),
                            fast._noise([lined[1]])[0])
    push_tick(fast)
    assert same_bits(later["ranges"], want)


def test_a_resent_action_is_not_validated_again(monkeypatch):
    world, _ = swarm_pair(1)
    args = {"speed": 0.4}
    world.act("l1", "drive", args)
    calls = []
    agent = world._agent
    monkeypatch.setattr(world, "_agent", lambda a: calls.append(a) or agent(a))
    world.act("l1", "drive", args)
    assert not calls and world.robots["l1"]["speed"] == 0.4 * world.robots["l1"]["factor"]
    args["speed"] = 0.2                                # the same dict, changed in place
    world.act("l1", "drive", args)
    assert calls == ["l1"] and world.robots["l1"]["speed"] == 0.2 * world.robots["l1"]["factor"]
    world.act("l1", "stop", None)
    world.act("l1", "stop", None)
    assert world.robots["l1"]["speed"] == 0.0 and world.robots["l1"]["action"] == "stop"
    world.act("l1", "drive", args)                     # the same dict after another action
    assert world.robots["l1"]["speed"] == 0.2 * world.robots["l1"]["factor"]
    args["speed"] = "fast"
    with pytest.raises(WorldError, match="must be a number"):
        world.act("l1", "drive", args)
    del args["speed"]
    args["sped"] = 0.4
    with pytest.raises(WorldError, match="no argument 'sped'"):
        world.act("l1", "drive", args)
    with pytest.raises(WorldError, match="no agent"):
        world.act("l9", "drive", {"speed": 0.4})
