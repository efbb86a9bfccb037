"""The formation rule: places from id and N (tables derived by hand from the rule), the paper's
three-robot line, and cohesion's reach in a block."""

import math

import pytest

from hsi.config import AgentParams, load_world
from hsi.lattice import columns, depth_rows, place, reach
from hsi.swarm import cohesion
from hsi.swarm.grammar import Action


def test_three_in_a_line_is_the_papers_rule():
    # the paper (Section III): C moves the upper robot down by y_offset, the lower one up, the middle stays
    y_c, s, y_off = 1.25, 0.6, 0.3
    before = [cohesion.lateral_target(place(i, 3).rank, y_c, s) for i in range(3)]
    s_c = cohesion.next_spacing(s, Action.CLOSER, y_off, 0.3, 10.0)
    after = [cohesion.lateral_target(place(i, 3).rank, y_c, s_c) for i in range(3)]
    assert before == pytest.approx([0.65, 1.25, 1.85])
    assert after == pytest.approx([before[0] + y_off, before[1], before[2] - y_off])
    assert all(place(i, 3).row == 0 and place(i, 3).rows == 1 for i in range(3))


@pytest.mark.parametrize("n", [1, 2, 5, 300])
def test_a_line_is_one_row_ranked_as_before(n):
    assert [place(i, n).rank for i in range(n)] == [i - (n - 1) / 2 for i in range(n)]


@pytest.mark.parametrize(("n", "cols"), [(1, 1), (2, 2), (3, 2), (4, 2), (5, 3), (9, 3), (10, 4), (100, 10), (1000, 32), (10000, 100)])
def test_a_block_is_square_ish(n, cols):
    assert columns(n, "grid") == cols  # ceil(sqrt(n))


def test_grid_places_by_hand():
    # 7 robots, 3 columns: rows [0 1 2], [3 4 5], [6] (the short row shifted floor((3-1)/2) = 1 place)
    got = [(place(i, 7, "grid").row, place(i, 7, "grid").rank) for i in range(7)]
    assert got == [(0, -1), (0, 0), (0, 1), (1, -1), (1, 0), (1, 1), (2, 0)]
    assert place(0, 7, "grid").rows == 3 and depth_rows(7, "grid") == 2


def test_hex_shifts_odd_rows_by_half():
    got = [place(i, 6, "hex", 3).rank for i in range(6)]
    assert got == [-1, 0, 1, -0.5, 0.5, 1.5]
    assert reach(6, "hex", 3) == 1.5


def test_a_short_row_stays_on_the_lattice():
    # 4 columns, 6 robots: the second row holds 2, shifted by 1 place: ranks -0.5, 0.5
    assert [place(i, 6, "grid", 4).rank for i in (4, 5)] == [-0.5, 0.5]


@pytest.mark.parametrize("n", [2, 7, 10, 100, 1000])
def test_every_place_is_distinct_and_reach_is_the_outermost(n):
    for shape in ("line", "grid", "hex"):
        places = [place(i, n, shape) for i in range(n)]
        assert len({(p.row, p.rank) for p in places}) == n
        assert reach(n, shape) == max(abs(p.rank) for p in places)


def test_a_step_moves_the_outermost_robot_by_about_sqrt_n_halves():
    for n in (100, 1000, 10000):
        assert reach(n, "grid") * 0.3 == pytest.approx((math.isqrt(n - 1) + 1 - 1) / 2 * 0.3)
        assert reach(n, "grid") <= math.sqrt(n) / 2 + 0.5
        assert reach(n, "line") == (n - 1) / 2


def test_out_of_range_ids_are_refused():
    with pytest.raises(ValueError):
        place(3, 3)


@pytest.mark.parametrize("n", [10, 100, 1000])
def test_the_field_block_fits_and_every_goal_is_across_the_line(n):
    world = load_world("field", robots=n)
    s = world.swarm
    pitch = s.row_pitch
    starts = [(world.start_x(i), world.start_y(i)) for i in range(n)]
    d = min(math.dist(a, b) for k, a in enumerate(starts) for b in starts[k + 1:]) if n <= 100 else None
    if d is not None:
        assert d == pytest.approx(min(s.spacing, pitch))
    for i in range(n):
        p = AgentParams.from_world(world, i)
        assert p.place == s.place(i)
        assert p.own_start_x == pytest.approx(s.start_x + (p.place.rows - 1 - p.place.row) * pitch)
        assert p.own_goal_x - p.own_start_x == pytest.approx(s.goal_x - s.start_x)  # every robot drives the same distance
        assert p.own_goal_x >= s.goal_x  # every robot ends across the goal line
        assert p.own_goal_x + world.robot.radius < world.length
        y = world.start_y(i)
        assert world.robot.radius < y < world.width - world.robot.radius
    # the spacing bound keeps the widest row inside the arena
    p0 = AgentParams.from_world(world, 0)
    edge = world.centre_y + reach(n, "grid") * p0.max_spacing
    assert edge <= world.width - world.robot.radius - s.wall_margin + 1e-9


def test_a_line_world_keeps_the_old_geometry():
    world = load_world("testbed3")
    assert world.length == world.arena.length == 2.5
    assert [world.start_x(i) for i in range(3)] == [0.5] * 3
    p = AgentParams.from_world(world, 2)
    assert (p.own_start_x, p.own_goal_x, p.rank) == (0.5, 2.0, 1.0)


def _world_file(tmp_path, swarm_extra: str, walls: str = "") -> str:
    text = f"""name = "t"
[arena]
length = 8.0
width = "auto"
{walls}
[swarm]
count = 9
start_x = 1.0
spacing = 0.6
goal_x = 7.0
y_offset = 0.3
{swarm_extra}
"""
    path = tmp_path / "t.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(("extra", "walls", "says"), [
    ('formation = "circle"', "", "formation"),
    ('formation = "grid"\ncolumns = 0', "", "columns"),
    ('formation = "grid"\nrow_spacing = 0.2', "", "row spacing"),
    ('formation = "grid"', "[[walls]]\nx = 1.5\nopenings = [[1.0, 2.0]]", "front row"),  # the front row starts at 2.2 m
])
def test_bad_formations_are_one_line_errors(tmp_path, extra, walls, says):
    from hsi.config import ConfigError

    with pytest.raises(ConfigError) as e:
        load_world(_world_file(tmp_path, extra, walls))
    assert says in str(e.value) and "\n" not in str(e.value)


def test_a_grid_world_from_a_file(tmp_path):
    world = load_world(_world_file(tmp_path, 'formation = "grid"'))
    assert world.swarm.depth == pytest.approx(2 * 0.6) and world.length == pytest.approx(8.0 + 1.2)
    assert world.width == pytest.approx(2 * 1 * 0.6 + 2.0)


def test_a_wedge_by_hand():
    # robot 0 at the tip (front row), then two in every row behind it: odd ids on the right (-k/2), even on the left
    got = [(place(i, 5, "wedge").row, place(i, 5, "wedge").rank) for i in range(5)]
    assert got == [(0, 0.0), (1, -0.5), (1, 0.5), (2, -1.0), (2, 1.0)]
    assert place(0, 5, "wedge").rows == 3 and depth_rows(5, "wedge") == 2 and reach(5, "wedge") == 1.0
    assert [place(i, 4, "wedge").rank for i in range(4)] == [0.0, -0.5, 0.5, -1.0] and reach(4, "wedge") == 1.0


@pytest.mark.parametrize("n", [1, 2, 7, 10, 100])
def test_a_wedge_is_on_the_hex_lattice_one_spacing_between_neighbours(n):
    from hsi.lattice import pitch

    s = 0.6
    pts = [(place(i, n, "wedge").rank * s, -place(i, n, "wedge").row * pitch("wedge", s)) for i in range(n)]
    assert len(set(pts)) == n and reach(n, "wedge") == max(abs(place(i, n, "wedge").rank) for i in range(n))
    for a, b in [(a, b) for a, b in ((0, 1), (0, 2), *((k, k + 2) for k in range(1, n - 2))) if b < n]:  # along each arm
        assert math.dist(pts[a], pts[b]) == pytest.approx(s)
    assert min((math.dist(p, q) for i, p in enumerate(pts) for q in pts[i + 1:]), default=s) == pytest.approx(s)
