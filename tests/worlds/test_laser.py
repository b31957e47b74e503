"""Split-and-merge line extraction on synthetic laser scans with known box angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hitab_cli.worlds.boxpush import laser

ANGLES = laser.ray_angles(181)


def scene(angle_deg: float, distance: float, offset: float = 0.0, length: float = 1.5,
          depth: float = 0.2, pushers: tuple[float, ...] = (-0.55, 0.55),
          wall_at: float | None = None):
    """Edges and circles (sensor frame: x ahead, y left) of a box whose back face's centre
    is `distance` ahead, tilted so that its left end is ahead by `angle_deg` (BoxAngle), with
    Flockbots touching its back face at `pushers` (m along the face from its centre)."""
    th = math.radians(angle_deg)
    d = np.array([math.sin(th), math.cos(th)])       # right end -> left end
    n = np.array([math.cos(th), -math.sin(th)])      # away from the sensor
    c = np.array([distance, offset])
    r_end, l_end = c - d * length / 2, c + d * length / 2
    corners = [r_end, l_end, l_end + n * depth, r_end + n * depth]
    edges = [(*a, *b) for a, b in zip(corners, corners[1:] + corners[:1])]
    if wall_at is not None:
        edges.append((wall_at, -4.0, wall_at, 4.0))
    circles = []
    for along in pushers:
        p = c + along * d - n * 0.09
        circles.append((p[0], p[1], 0.089))
    return np.array(edges, dtype=float), np.array(circles, dtype=float).reshape(-1, 3)


def scan(angle_deg, distance, noise=0.0, rng=None, line_range=1.8, **kw):
    edges, circles = scene(angle_deg, distance, **kw)
    ranges = laser.cast_geometry((0.0, 0.0), 0.0, ANGLES, 8.0, edges, circles)
    if noise:
        ranges = laser.add_noise(ranges, noise, rng)
    return laser.extract_lines(ANGLES, ranges, line_range, threshold=max(0.03, 4 * noise))


def true_distance(angle_deg, distance, offset=0.0):
    th = math.radians(angle_deg)
    return abs(distance * math.cos(th) - offset * math.sin(th))


@pytest.mark.parametrize("angle", [-15.0, -5.0, 0.0, 3.0, 12.0])
def test_noise_free_scan_recovers_angle_and_distance(angle):
    line = laser.box_line(scan(angle, 1.0))
    assert line is not None
    assert line.angle == pytest.approx(math.radians(angle), abs=math.radians(0.05))
    assert line.distance == pytest.approx(true_distance(angle, 1.0), abs=1e-3)


def test_left_end_ahead_gives_positive_angle():
    assert laser.box_line(scan(8.0, 1.0)).angle > 0
    assert laser.box_line(scan(-8.0, 1.0)).angle < 0


def test_collinear_pieces_merge_across_an_occluding_pusher():
    # One Flockbot in the middle splits the visible face in two; merging rejoins them.
    line = laser.box_line(scan(4.0, 1.0, pushers=(0.1,)))
    assert line.length > 1.3
    assert line.angle == pytest.approx(math.radians(4.0), abs=math.radians(0.05))


def test_noisy_scans_mean_error_within_a_degree():
    rng = np.random.default_rng(1)
    errors = []
    for _ in range(200):
        angle = float(rng.uniform(-20.0, 20.0))
        dist = float(rng.uniform(0.7, 1.4))
        off = float(rng.uniform(-0.1, 0.1))
        line = laser.box_line(scan(angle, dist, noise=0.01, rng=rng, offset=off))
        assert line is not None
        errors.append(abs(math.degrees(line.angle) - angle))
        assert line.distance == pytest.approx(true_distance(angle, dist, off), abs=0.03)
    errors = np.array(errors)
    assert errors.mean() < 1.0
    assert (errors > 5.0).mean() < 0.05


def test_line_range_keeps_a_wall_from_being_the_longest_line():
    far_wall = dict(wall_at=3.0)
    near = laser.box_line(scan(5.0, 1.0, line_range=1.8, **far_wall))
    assert near.angle == pytest.approx(math.radians(5.0), abs=math.radians(0.1))
    whole = laser.box_line(scan(5.0, 1.0, line_range=8.0, **far_wall))
    assert whole.angle == pytest.approx(0.0, abs=math.radians(0.1))   # the wall
    assert whole.distance == pytest.approx(3.0, abs=0.01)


def test_box_out_of_line_range_gives_no_line_and_a_forward_fallback():
    edges, circles = scene(0.0, 2.5, pushers=())
    ranges = laser.cast_geometry((0.0, 0.0), 0.0, ANGLES, 8.0, edges, circles)
    assert laser.box_line(laser.extract_lines(ANGLES, ranges, 1.8)) is None
    assert laser.fallback_distance(ANGLES, ranges, 8.0) == pytest.approx(2.5, abs=1e-9)
    empty = np.full(len(ANGLES), np.inf)
    assert laser.extract_lines(ANGLES, empty, 1.8) == []
    assert laser.fallback_distance(ANGLES, empty, 8.0) == 8.0


def test_noise_leaves_misses_alone_and_ranges_non_negative():
    ranges = np.array([np.inf, 0.001, 1.0, np.inf])
    noisy = laser.add_noise(ranges, 0.5, np.random.default_rng(0))
    assert np.isinf(noisy[[0, 3]]).all()
    assert (noisy[[1, 2]] >= 0).all()
    assert noisy[2] != 1.0


def test_vectorized_cast_matches_pymunk_segment_queries():
    pymunk = pytest.importorskip("pymunk")
    space = pymunk.Space()
    box = pymunk.Body(1.0, 1.0)
    box.position, box.angle = (0.3, 1.2), 0.2
    poly = pymunk.Poly.create_box(box, (1.5, 0.2))
    bot = pymunk.Body(1.0, 1.0)
    bot.position = (-0.5, 0.9)
    circle = pymunk.Circle(bot, 0.089)
    space.add(box, poly, bot, circle)
    corners = poly.get_vertices()
    edges = [(*box.local_to_world(a), *box.local_to_world(b))
             for a, b in zip(corners, corners[1:] + corners[:1])]
    origin, heading = (0.05, -0.1), math.pi / 2 + 0.05
    mine = laser.cast_geometry(origin, heading, ANGLES, 8.0, np.array(edges),
                               np.array([(-0.5, 0.9, 0.089)]))
    ref = laser.cast(space, origin, heading, ANGLES, 8.0, pymunk.ShapeFilter())
    assert np.isfinite(ref).sum() > 20
    assert np.array_equal(np.isfinite(mine), np.isfinite(ref))
    hit = np.isfinite(ref)
    assert np.allclose(mine[hit], ref[hit], atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(angle=st.floats(-30.0, 30.0), distance=st.floats(0.6, 1.5), offset=st.floats(-0.2, 0.2))
# A few side-face points within the split threshold (4 cm) of the front face can stay on its
# line and tilt the fit: about 1 in 4000 scenes, by at most about 0.2 deg (this one 0.18 deg);
# the rest are exact to 1e-13 deg. Alpha is 11.5 deg.
@example(angle=23.8203125, distance=1.2945178332586411, offset=0.13598945955232528)
def test_noise_free_extraction_property(angle, distance, offset):
    line = laser.box_line(scan(angle, distance, offset=offset))
    assert line is not None
    assert math.degrees(line.angle) == pytest.approx(angle, abs=0.25)
    assert line.distance == pytest.approx(true_distance(angle, distance, offset), abs=2e-3)
