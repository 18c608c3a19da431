"""ORCA as RVO2 2.0.3 computes it, over arrays and compiled with numba.

RVO2 (van den Berg, Guy, Snape, Lin & Manocha; the library pyrvo 0.4.3 binds) is the reference
implementation of "Reciprocal n-body collision avoidance" (van den Berg et al. 2011). This is
its algorithm transcribed operation by operation: its float32 arithmetic in the same order
(a vector divided by a scalar is multiplied by the scalar's reciprocal, as RVO2's `Vector2`
does), its agent k-d tree with the agent list that each build reorders in place (which decides
between neighbours at exactly equal distances), its obstacle tree with the obstacles it splits,
its neighbour lists kept sorted by insertion, and its three linear programs. Its velocities are
RVO2's, bit for bit: `tests/test_orca.py` runs RVO2's own examples (Circle, Blocks and
Roadmap's agents) and random scenes with walls through both and compares every agent's
position and velocity at every step.

Why not pyrvo: a crowd step called pyrvo about a dozen times per person (five setters and two
getters per solve, twice while the robot is near), each a Python call, which cost more than
the solve; and pyrvo's state cannot be copied. Here the state is a few numpy arrays that the
caller writes and reads in one assignment each, one compiled call runs a step, and a step can
compute the new velocities of a subset of the agents only (the counterfactual without the
robot needs those near it).

Recursion is written with explicit stacks, visiting the nodes in the order RVO2's recursion
does (that order decides between ties)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit

F = np.float32
EPS = F(1e-5)  # RVO_EPSILON
ZERO, HALF, ONE = F(0.0), F(0.5), F(1.0)
INF = F(np.inf)
MAX_LEAF = 10  # RVO_MAX_LEAF_SIZE

# Columns of an agent's row in `Simulator.agents` (float32).
PX, PY, VX, VY, PREF_X, PREF_Y, RADIUS, MAX_SPEED, NEIGHBOR_DIST, HORIZON, HORIZON_OBST = range(11)
_COLUMNS = 11


def _det(ax: np.float32, ay: np.float32, bx: np.float32, by: np.float32) -> np.float32:
    return ax * by - ay * bx


def _left_of(a: tuple, b: tuple, c: tuple) -> np.float32:
    """RVO2's leftOf(a, b, c) = det(a - c, b - a), in float32."""
    return _det(a[0] - c[0], a[1] - c[1], b[0] - a[0], b[1] - a[1])


def _normalize(x: np.float32, y: np.float32) -> tuple[np.float32, np.float32]:
    inv = ONE / np.sqrt(x * x + y * y)
    return x * inv, y * inv


class Obstacles:
    """RVO2's obstacles (polygon vertices, counter-clockwise; a 2-vertex polygon is a wall
    segment) and its obstacle k-d tree, built as `processObstacles` builds it: splitting the
    obstacles that straddle a node's line, so that there may be more vertices than were
    added. Arrays: `point`, `direction` (m, 2) float32, `next`, `prev` (m,) int64, `convex`
    (m,) bool; the tree `node` (k, 3) int64 rows (obstacle, left, right), -1 for none, root 0."""

    def __init__(self, polygons: Sequence[Sequence[tuple[float, float]]]) -> None:
        point: list[tuple[np.float32, np.float32]] = []
        direction: list[tuple[np.float32, np.float32]] = []
        nxt: list[int] = []
        prev: list[int] = []
        convex: list[bool] = []
        for vertices in polygons:
            v = [(F(x), F(y)) for x, y in vertices]
            n = len(v)
            if n < 2:
                raise ValueError("an obstacle needs at least 2 vertices")
            start = len(point)
            for i in range(n):
                k = len(point)
                point.append(v[i])
                nxt.append(-1)
                prev.append(-1)
                if i != 0:
                    prev[k] = k - 1
                    nxt[k - 1] = k
                if i == n - 1:
                    nxt[k] = start
                    prev[start] = k
                following = v[0 if i == n - 1 else i + 1]
                direction.append(_normalize(following[0] - v[i][0], following[1] - v[i][1]))
                if n == 2:
                    convex.append(True)
                else:
                    before = v[n - 1 if i == 0 else i - 1]
                    convex.append(bool(_left_of(before, v[i], following) >= ZERO))
        self._point, self._direction = point, direction
        self._next, self._prev, self._convex = nxt, prev, convex
        self._nodes: list[list[int]] = []
        if point:
            self._build(list(range(len(point))))
        self.point = np.array(point, dtype=F).reshape(len(point), 2)
        self.direction = np.array(direction, dtype=F).reshape(len(point), 2)
        self.next = np.array(nxt, dtype=np.int64)
        self.prev = np.array(prev, dtype=np.int64)
        self.convex = np.array(convex, dtype=np.bool_)
        self.node = np.array(self._nodes, dtype=np.int64).reshape(len(self._nodes), 3)
        # What the kernels take: (m, 4) float32 point and direction, (m, 3) int64 next,
        # previous and convex.
        self.packed_f = np.ascontiguousarray(np.hstack([self.point, self.direction]))
        self.packed_i = np.stack([self.next, self.prev, self.convex.astype(np.int64)], axis=1)
        del self._point, self._direction, self._next, self._prev, self._convex, self._nodes

    def __len__(self) -> int:
        return len(self.point)

    def _build(self, obstacles: list[int]) -> int:
        """buildObstacleTreeRecursive: the node's index (its children built after it)."""
        if not obstacles:
            return -1
        p, nxt = self._point, self._next
        node = len(self._nodes)
        self._nodes.append([-1, -1, -1])
        optimal, min_left, min_right = 0, len(obstacles), len(obstacles)
        for i, o_i1 in enumerate(obstacles):
            left_size = right_size = 0
            o_i2 = nxt[o_i1]
            for j, o_j1 in enumerate(obstacles):
                if i == j:
                    continue
                o_j2 = nxt[o_j1]
                j1 = _left_of(p[o_i1], p[o_i2], p[o_j1])
                j2 = _left_of(p[o_i1], p[o_i2], p[o_j2])
                if j1 >= -EPS and j2 >= -EPS:
                    left_size += 1
                elif j1 <= EPS and j2 <= EPS:
                    right_size += 1
                else:
                    left_size += 1
                    right_size += 1
                if (max(left_size, right_size), min(left_size, right_size)) >= (
                    max(min_left, min_right),
                    min(min_left, min_right),
                ):
                    break
            if (max(left_size, right_size), min(left_size, right_size)) < (
                max(min_left, min_right),
                min(min_left, min_right),
            ):
                min_left, min_right, optimal = left_size, right_size, i
        left: list[int] = []
        right: list[int] = []
        o_i1 = obstacles[optimal]
        o_i2 = nxt[o_i1]
        for j, o_j1 in enumerate(obstacles):
            if j == optimal:
                continue
            o_j2 = nxt[o_j1]
            j1 = _left_of(p[o_i1], p[o_i2], p[o_j1])
            j2 = _left_of(p[o_i1], p[o_i2], p[o_j2])
            if j1 >= -EPS and j2 >= -EPS:
                left.append(o_j1)
            elif j1 <= EPS and j2 <= EPS:
                right.append(o_j1)
            else:
                # Split obstacle j where the line of obstacle i crosses it.
                a1, a2, b1, b2 = p[o_i1], p[o_i2], p[o_j1], p[o_j2]
                t = _det(a2[0] - a1[0], a2[1] - a1[1], b1[0] - a1[0], b1[1] - a1[1]) / _det(
                    a2[0] - a1[0], a2[1] - a1[1], b1[0] - b2[0], b1[1] - b2[1]
                )
                split = (b1[0] + t * (b2[0] - b1[0]), b1[1] + t * (b2[1] - b1[1]))
                new = len(p)
                p.append(split)
                self._direction.append(self._direction[o_j1])
                nxt.append(o_j2)
                self._prev.append(o_j1)
                self._convex.append(True)
                nxt[o_j1] = new
                self._prev[o_j2] = new
                if j1 > ZERO:
                    left.append(o_j1)
                    right.append(new)
                else:
                    right.append(o_j1)
                    left.append(new)
        self._nodes[node][0] = o_i1
        self._nodes[node][1] = self._build(left)
        self._nodes[node][2] = self._build(right)
        return node


class Simulator:
    """RVO2's simulator over arrays: one float32 row per agent in `agents` (columns PX to
    HORIZON_OBST), the agents' `max_neighbors`, the k-d tree's agent list `order` (as RVO2
    keeps it from build to build), and the obstacles. The caller writes rows directly;
    `add_agent` appends one with the defaults, as RVO2's addAgent does. Python floats written
    into the arrays are rounded to float32 as pyrvo rounds them."""

    def __init__(
        self,
        time_step: float,
        neighbor_dist: float,
        max_neighbors: int,
        time_horizon: float,
        time_horizon_obst: float,
        radius: float,
        max_speed: float,
        obstacles: Obstacles | None = None,
    ) -> None:
        self.time_step = F(time_step)
        self.defaults = np.zeros(_COLUMNS, dtype=F)
        self.defaults[[RADIUS, MAX_SPEED, NEIGHBOR_DIST, HORIZON, HORIZON_OBST]] = (
            radius,
            max_speed,
            neighbor_dist,
            time_horizon,
            time_horizon_obst,
        )
        self.default_max_neighbors = int(max_neighbors)
        self.obstacles = obstacles if obstacles is not None else Obstacles([])
        self._rows = np.zeros((8, _COLUMNS), dtype=F)
        self._max_neighbors = np.zeros(8, dtype=np.int64)
        self._order = np.zeros(8, dtype=np.int64)
        self.n = 0
        self._n_order = 0  # agents in the tree's list (RVO2 appends new ones at its next build)

    @property
    def agents(self) -> np.ndarray:
        """The agents' rows (n, 11), a view: writing into it sets their state."""
        return self._rows[: self.n]

    @property
    def max_neighbors(self) -> np.ndarray:
        """The agents' neighbour caps (n,), a view."""
        return self._max_neighbors[: self.n]

    @property
    def order(self) -> np.ndarray:
        """The k-d tree's agent list as the last build left it (a copy)."""
        return self._order[: self._n_order].copy()

    def add_agent(self, xy: tuple[float, float]) -> int:
        """A new agent at `xy` with the defaults; its number (agents are numbered in order)."""
        if self.n == len(self._rows):
            grow = 2 * len(self._rows)
            self._rows = np.concatenate([self._rows, np.zeros_like(self._rows)])[:grow]
            self._max_neighbors = np.concatenate(
                [self._max_neighbors, np.zeros_like(self._max_neighbors)]
            )
            self._order = np.concatenate([self._order, np.zeros_like(self._order)])
        a = self.n
        self._rows[a] = self.defaults
        self._rows[a, PX], self._rows[a, PY] = xy
        self._max_neighbors[a] = self.default_max_neighbors
        self.n += 1
        return a

    def place(
        self,
        agent: int,
        xy: tuple[float, float],
        radius: float | None = None,
        max_speed: float | None = None,
    ) -> None:
        """Put `agent` at `xy`, standing and preferring to stand, and set what is given."""
        row = self._rows[agent]
        row[PX], row[PY] = xy
        row[VX : PREF_Y + 1] = 0.0
        if radius is not None:
            row[RADIUS] = radius
        if max_speed is not None:
            row[MAX_SPEED] = max_speed

    def renewed_copy(self) -> Simulator:
        """A copy whose k-d tree's agent list is forgotten (`renew`)."""
        clone = self.copy()
        clone.renew()
        return clone

    def renew(self) -> None:
        """Forget the tree's agent order, as a new simulator holding the same agents (added
        in index order) has none: its first build lists them in index order."""
        self._n_order = 0

    def copy(self) -> Simulator:
        """An independent copy, the tree's agent order included."""
        clone = object.__new__(Simulator)
        clone.__dict__.update(self.__dict__)
        clone.defaults = self.defaults.copy()
        clone._rows = self._rows.copy()
        clone._max_neighbors = self._max_neighbors.copy()
        clone._order = self._order.copy()
        return clone

    def _kernel_args(self) -> tuple:
        o = self.obstacles
        return (
            self._rows,
            self._max_neighbors,
            self.n,
            self._order,
            self._n_order,
            o.packed_f,
            o.packed_i,
            o.node,
            self.time_step,
        )

    def step(self) -> None:
        """RVO2's doStep: every agent's new velocity, then each takes it and moves."""
        self._n_order = _do_step(*self._kernel_args())

    def new_velocities(self, which: np.ndarray) -> np.ndarray:
        """The velocities (len(which), 2) float32 that a step would give the agents `which`,
        without moving anyone. The tree is built as a step builds it (its agent list is
        reordered the same way), so what follows is as if a step had run and the caller then
        wrote every moved agent's row again."""
        out = np.empty((len(which), 2), dtype=F)
        self._n_order = _velocities(*self._kernel_args(), np.asarray(which, dtype=np.int64), out)
        return out

    def solve(
        self,
        agents: np.ndarray,
        xy: np.ndarray,
        vel: np.ndarray,
        pref: np.ndarray | None,
        robot: int,
        robot_state: tuple[float, float, float, float, float],
        which: np.ndarray | None = None,
    ) -> np.ndarray:
        """One call for a crowd's step: write the agents' rows (float64 in, rounded as pyrvo
        rounds), the robot's (`robot_state`: x, y, vx, vy and its radius, or a negative radius
        to keep it; its preferred velocity is its velocity), then with `which` None a whole
        step, returning the agents' new velocities (n, 2) float64, else only those of
        `agents[which]`, nobody moving (`new_velocities`)."""
        no_pref = _NO_ROWS if pref is None else pref
        result, self._n_order = _solve(
            *self._kernel_args(),
            agents,
            xy,
            vel,
            no_pref,
            robot,
            robot_state,
            _NO_INDEX if which is None else which,
            which is None,
        )
        return result


_NO_ROWS = np.empty((0, 2))
_NO_INDEX = np.empty(0, dtype=np.int64)


# --- compiled kernels ---------------------------------------------------------------------

_jit = njit(cache=True, nogil=True, error_model="numpy")


@_jit
def _build_tree(rows, n, order, n_order, t_int, t_flt):
    """buildAgentTree: append agents added since the last build, then split recursively."""
    for a in range(n_order, n):
        order[a] = a
    n_order = n
    if n == 0:
        return n_order
    stack = np.empty((2 * n + 8, 3), dtype=np.int64)
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, n, 0
    top = 1
    while top > 0:
        top -= 1
        begin, end, node = stack[top, 0], stack[top, 1], stack[top, 2]
        t_int[node, 0], t_int[node, 1] = begin, end
        a = order[begin]
        min_x = max_x = rows[a, 0]
        min_y = max_y = rows[a, 1]
        for i in range(begin + 1, end):
            x, y = rows[order[i], 0], rows[order[i], 1]
            max_x = x if max_x < x else max_x  # std::max(maxX, x)
            min_x = x if x < min_x else min_x  # std::min(minX, x)
            max_y = y if max_y < y else max_y
            min_y = y if y < min_y else min_y
        t_flt[node, 0], t_flt[node, 1], t_flt[node, 2], t_flt[node, 3] = min_x, max_x, min_y, max_y
        if end - begin > MAX_LEAF:
            vertical = max_x - min_x > max_y - min_y
            col = 0 if vertical else 1
            split = HALF * ((max_x + min_x) if vertical else (max_y + min_y))
            left, right = begin, end
            while left < right:
                while left < right and rows[order[left], col] < split:
                    left += 1
                while right > left and rows[order[right - 1], col] >= split:
                    right -= 1
                if left < right:
                    order[left], order[right - 1] = order[right - 1], order[left]
                    left += 1
                    right -= 1
            if left == begin:
                left += 1
                right += 1
            t_int[node, 2] = node + 1
            t_int[node, 3] = node + 2 * (left - begin)
            stack[top, 0], stack[top, 1], stack[top, 2] = left, end, t_int[node, 3]
            stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2] = begin, left, node + 1
            top += 2
    return n_order


@_jit
def _insert_agent(rows, me, other, range_sq, cap, nb_d, nb_i, count):
    """insertAgentNeighbor: returns (count, range_sq)."""
    if me == other:
        return count, range_sq
    dx = rows[me, 0] - rows[other, 0]
    dy = rows[me, 1] - rows[other, 1]
    dist_sq = dx * dx + dy * dy
    if dist_sq < range_sq:
        if count < cap:
            count += 1
        _insert_sorted(nb_d, nb_i, count - 1, dist_sq, other)
        if count == cap:
            range_sq = nb_d[count - 1]
    return count, range_sq


@_jit
def _insert_sorted(nb_d, nb_i, last, dist_sq, item):
    """RVO2's insertion into a neighbour list sorted by distance: from slot `last` (a new
    slot, or the farthest one, dropped), shift every farther neighbour one slot on and put
    `item` before them (after any at exactly its distance)."""
    i = last
    while i != 0 and dist_sq < nb_d[i - 1]:
        nb_d[i] = nb_d[i - 1]
        nb_i[i] = nb_i[i - 1]
        i -= 1
    nb_d[i] = dist_sq
    nb_i[i] = item


@_jit
def _pos(x):
    """std::max(0.0F, x)."""
    return x if ZERO < x else ZERO


@_jit
def _box_dist_sq(t_flt, node, px, py):
    """The squared distance from (px, py) to a node's bounding box (min x, max x, min y,
    max y), as queryAgentTreeRecursive sums it."""
    a = _pos(t_flt[node, 0] - px)
    b = _pos(px - t_flt[node, 1])
    c = _pos(t_flt[node, 2] - py)
    d = _pos(py - t_flt[node, 3])
    return a * a + b * b + c * c + d * d


@_jit
def _agent_neighbors(rows, me, order, t_int, t_flt, range_sq, cap, nb_d, nb_i, s_node, s_dist):
    """computeAgentNeighbors, visiting the nodes in queryAgentTreeRecursive's order: a stack
    of (node, its distance), each tested against the range as it comes up (the range shrinks
    as the list fills, as between RVO2's two recursive calls)."""
    count = 0
    px, py = rows[me, 0], rows[me, 1]
    s_node[0], s_dist[0] = 0, -INF
    top = 1
    while top > 0:
        top -= 1
        node = s_node[top]
        if not s_dist[top] < range_sq:
            continue
        begin, end = t_int[node, 0], t_int[node, 1]
        if end - begin <= MAX_LEAF:
            for i in range(begin, end):
                count, range_sq = _insert_agent(
                    rows, me, order[i], range_sq, cap, nb_d, nb_i, count
                )
            continue
        lft, rgt = t_int[node, 2], t_int[node, 3]
        dist_left = _box_dist_sq(t_flt, lft, px, py)
        dist_right = _box_dist_sq(t_flt, rgt, px, py)
        if dist_left < dist_right:
            if dist_left < range_sq:
                s_node[top], s_dist[top] = rgt, dist_right
                s_node[top + 1], s_dist[top + 1] = lft, dist_left
                top += 2
        elif dist_right < range_sq:
            s_node[top], s_dist[top] = lft, dist_left
            s_node[top + 1], s_dist[top + 1] = rgt, dist_right
            top += 2
    return count


@_jit
def _insert_obstacle(px, py, o, o_point, o_next, range_sq, nb_d, nb_i, count):
    """insertObstacleNeighbor."""
    o2 = o_next[o]
    ax, ay = o_point[o, 0], o_point[o, 1]
    bx, by = o_point[o2, 0], o_point[o2, 1]
    ex, ey = bx - ax, by - ay
    r = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
    if r < ZERO:
        dx, dy = px - ax, py - ay
    elif r > ONE:
        dx, dy = px - bx, py - by
    else:
        dx, dy = px - (ax + r * ex), py - (ay + r * ey)
    dist_sq = dx * dx + dy * dy
    if dist_sq < range_sq:
        count += 1
        _insert_sorted(nb_d, nb_i, count - 1, dist_sq, o)
    return count


@_jit
def _left_of_point(ax, ay, bx, by, cx, cy):
    return (ax - cx) * (by - ay) - (ay - cy) * (bx - ax)


@_jit
def _obstacle_neighbors(px, py, range_sq, o_point, o_next, o_node, nb_d, nb_i, s_node, s_phase):
    """computeObstacleNeighbors in queryObstacleTreeRecursive's order: a node's near side,
    then the node's own obstacle, then its far side (a stack of (node, phase))."""
    count = 0
    if len(o_node) == 0:
        return 0
    s_node[0], s_phase[0] = 0, 0
    top = 1
    while top > 0:
        top -= 1
        node, phase = s_node[top], s_phase[top]
        if node < 0:
            continue
        o1 = o_node[node, 0]
        o2 = o_next[o1]
        ax, ay = o_point[o1, 0], o_point[o1, 1]
        bx, by = o_point[o2, 0], o_point[o2, 1]
        left_of_line = _left_of_point(ax, ay, bx, by, px, py)
        near = o_node[node, 1] if left_of_line >= ZERO else o_node[node, 2]
        far = o_node[node, 2] if left_of_line >= ZERO else o_node[node, 1]
        if phase == 0:
            s_node[top], s_phase[top] = node, 1
            s_node[top + 1], s_phase[top + 1] = near, 0
            top += 2
            continue
        ex, ey = bx - ax, by - ay
        dist_sq_line = left_of_line * left_of_line / (ex * ex + ey * ey)
        if dist_sq_line < range_sq:
            if left_of_line < ZERO:
                count = _insert_obstacle(px, py, o1, o_point, o_next, range_sq, nb_d, nb_i, count)
            s_node[top], s_phase[top] = far, 0
            top += 1
    return count


@_jit
def _lp1(lines, line_no, radius, opt_x, opt_y, direction_opt):
    """linearProgram1: (feasible, x, y)."""
    p_x, p_y, d_x, d_y = lines[line_no, 0], lines[line_no, 1], lines[line_no, 2], lines[line_no, 3]
    dot = p_x * d_x + p_y * d_y
    disc = dot * dot + radius * radius - (p_x * p_x + p_y * p_y)
    if disc < ZERO:
        return False, ZERO, ZERO
    sqrt_disc = np.sqrt(disc)
    t_left = -dot - sqrt_disc
    t_right = -dot + sqrt_disc
    for i in range(line_no):
        denominator = d_x * lines[i, 3] - d_y * lines[i, 2]
        numerator = lines[i, 2] * (p_y - lines[i, 1]) - lines[i, 3] * (p_x - lines[i, 0])
        if np.abs(denominator) <= EPS:
            if numerator < ZERO:
                return False, ZERO, ZERO
            continue
        t = numerator / denominator
        if denominator >= ZERO:
            t_right = t if t < t_right else t_right  # std::min(tRight, t)
        else:
            t_left = t if t_left < t else t_left  # std::max(tLeft, t)
        if t_left > t_right:
            return False, ZERO, ZERO
    if direction_opt:
        if opt_x * d_x + opt_y * d_y > ZERO:
            return True, p_x + t_right * d_x, p_y + t_right * d_y
        return True, p_x + t_left * d_x, p_y + t_left * d_y
    t = d_x * (opt_x - p_x) + d_y * (opt_y - p_y)
    if t < t_left:
        return True, p_x + t_left * d_x, p_y + t_left * d_y
    if t > t_right:
        return True, p_x + t_right * d_x, p_y + t_right * d_y
    return True, p_x + t * d_x, p_y + t * d_y


@_jit
def _lp2(lines, n_lines, radius, opt_x, opt_y, direction_opt):
    """linearProgram2: (the first line it failed on, or n_lines; x, y)."""
    if direction_opt:
        r_x, r_y = opt_x * radius, opt_y * radius
    elif opt_x * opt_x + opt_y * opt_y > radius * radius:
        inv = ONE / np.sqrt(opt_x * opt_x + opt_y * opt_y)
        r_x, r_y = (opt_x * inv) * radius, (opt_y * inv) * radius
    else:
        r_x, r_y = opt_x, opt_y
    for i in range(n_lines):
        if lines[i, 2] * (lines[i, 1] - r_y) - lines[i, 3] * (lines[i, 0] - r_x) > ZERO:
            ok, x, y = _lp1(lines, i, radius, opt_x, opt_y, direction_opt)
            if not ok:
                return i, r_x, r_y
            r_x, r_y = x, y
    return n_lines, r_x, r_y


@_jit
def _lp3(lines, n_lines, n_obst, begin, radius, r_x, r_y, proj):
    """linearProgram3."""
    distance = ZERO
    for i in range(begin, n_lines):
        pix, piy, dix, diy = lines[i, 0], lines[i, 1], lines[i, 2], lines[i, 3]
        if dix * (piy - r_y) - diy * (pix - r_x) > distance:
            for k in range(n_obst):
                proj[k, 0], proj[k, 1] = lines[k, 0], lines[k, 1]
                proj[k, 2], proj[k, 3] = lines[k, 2], lines[k, 3]
            n_proj = n_obst
            for j in range(n_obst, i):
                pjx, pjy, djx, djy = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
                determinant = dix * djy - diy * djx
                if np.abs(determinant) <= EPS:
                    if dix * djx + diy * djy > ZERO:
                        continue
                    q_x, q_y = HALF * (pix + pjx), HALF * (piy + pjy)
                else:
                    f = (djx * (piy - pjy) - djy * (pix - pjx)) / determinant
                    q_x, q_y = pix + f * dix, piy + f * diy
                ex, ey = djx - dix, djy - diy
                inv = ONE / np.sqrt(ex * ex + ey * ey)
                proj[n_proj, 0], proj[n_proj, 1] = q_x, q_y
                proj[n_proj, 2], proj[n_proj, 3] = ex * inv, ey * inv
                n_proj += 1
            fail, x, y = _lp2(proj, n_proj, radius, -diy, dix, True)
            if fail >= n_proj:
                r_x, r_y = x, y
            distance = dix * (piy - r_y) - diy * (pix - r_x)
    return r_x, r_y


@_jit
def _add_line(lines, n, p_x, p_y, d_x, d_y):
    lines[n, 0], lines[n, 1], lines[n, 2], lines[n, 3] = p_x, p_y, d_x, d_y
    return n + 1


@_jit
def _new_velocity(
    rows,
    me,
    o_nb,
    n_o_nb,
    o_point,
    o_dir,
    o_next,
    o_prev,
    o_convex,
    a_nb,
    n_a_nb,
    time_step,
    lines,
    proj,
):
    """computeNewVelocity: the obstacles' ORCA lines, the agents', then the linear programs."""
    px, py, vx, vy = rows[me, 0], rows[me, 1], rows[me, 2], rows[me, 3]
    radius, max_speed = rows[me, 6], rows[me, 7]
    n = 0
    inv_tho = ONE / rows[me, 10]
    for k in range(n_o_nb):
        o1 = o_nb[k]
        o2 = o_next[o1]
        r1x, r1y = o_point[o1, 0] - px, o_point[o1, 1] - py
        r2x, r2y = o_point[o2, 0] - px, o_point[o2, 1] - py
        covered = False
        for j in range(n):
            lpx, lpy, ldx, ldy = lines[j, 0], lines[j, 1], lines[j, 2], lines[j, 3]
            c1 = (inv_tho * r1x - lpx) * ldy - (inv_tho * r1y - lpy) * ldx - inv_tho * radius
            c2 = (inv_tho * r2x - lpx) * ldy - (inv_tho * r2y - lpy) * ldx - inv_tho * radius
            if c1 >= -EPS and c2 >= -EPS:
                covered = True
                break
        if covered:
            continue
        dist_sq1 = r1x * r1x + r1y * r1y
        dist_sq2 = r2x * r2x + r2y * r2y
        radius_sq = radius * radius
        ovx, ovy = o_point[o2, 0] - o_point[o1, 0], o_point[o2, 1] - o_point[o1, 1]
        s = ((-r1x) * ovx + (-r1y) * ovy) / (ovx * ovx + ovy * ovy)
        ex, ey = -r1x - s * ovx, -r1y - s * ovy
        dist_sq_line = ex * ex + ey * ey
        if s < ZERO and dist_sq1 <= radius_sq:
            if o_convex[o1]:
                inv = ONE / np.sqrt(r1y * r1y + r1x * r1x)
                n = _add_line(lines, n, ZERO, ZERO, -r1y * inv, r1x * inv)
            continue
        if s > ONE and dist_sq2 <= radius_sq:
            if o_convex[o2] and r2x * o_dir[o2, 1] - r2y * o_dir[o2, 0] >= ZERO:
                inv = ONE / np.sqrt(r2y * r2y + r2x * r2x)
                n = _add_line(lines, n, ZERO, ZERO, -r2y * inv, r2x * inv)
            continue
        if s >= ZERO and s <= ONE and dist_sq_line <= radius_sq:
            n = _add_line(lines, n, ZERO, ZERO, -o_dir[o1, 0], -o_dir[o1, 1])
            continue
        if s < ZERO and dist_sq_line <= radius_sq:
            if not o_convex[o1]:
                continue
            o2 = o1
            leg1 = np.sqrt(dist_sq1 - radius_sq)
            inv = ONE / dist_sq1
            llx, lly = (r1x * leg1 - r1y * radius) * inv, (r1x * radius + r1y * leg1) * inv
            rlx, rly = (r1x * leg1 + r1y * radius) * inv, ((-r1x) * radius + r1y * leg1) * inv
        elif s > ONE and dist_sq_line <= radius_sq:
            if not o_convex[o2]:
                continue
            o1 = o2
            leg2 = np.sqrt(dist_sq2 - radius_sq)
            inv = ONE / dist_sq2
            llx, lly = (r2x * leg2 - r2y * radius) * inv, (r2x * radius + r2y * leg2) * inv
            rlx, rly = (r2x * leg2 + r2y * radius) * inv, ((-r2x) * radius + r2y * leg2) * inv
        else:
            if o_convex[o1]:
                leg1 = np.sqrt(dist_sq1 - radius_sq)
                inv = ONE / dist_sq1
                llx, lly = (r1x * leg1 - r1y * radius) * inv, (r1x * radius + r1y * leg1) * inv
            else:
                llx, lly = -o_dir[o1, 0], -o_dir[o1, 1]
            if o_convex[o2]:
                leg2 = np.sqrt(dist_sq2 - radius_sq)
                inv = ONE / dist_sq2
                rlx, rly = (r2x * leg2 + r2y * radius) * inv, ((-r2x) * radius + r2y * leg2) * inv
            else:
                rlx, rly = o_dir[o1, 0], o_dir[o1, 1]
        left_neighbor = o_prev[o1]
        left_foreign = False
        right_foreign = False
        nlx, nly = -o_dir[left_neighbor, 0], -o_dir[left_neighbor, 1]
        if o_convex[o1] and llx * nly - lly * nlx >= ZERO:
            llx, lly = nlx, nly
            left_foreign = True
        if o_convex[o2] and rlx * o_dir[o2, 1] - rly * o_dir[o2, 0] <= ZERO:
            rlx, rly = o_dir[o2, 0], o_dir[o2, 1]
            right_foreign = True
        lcx, lcy = inv_tho * (o_point[o1, 0] - px), inv_tho * (o_point[o1, 1] - py)
        rcx, rcy = inv_tho * (o_point[o2, 0] - px), inv_tho * (o_point[o2, 1] - py)
        cvx, cvy = rcx - lcx, rcy - lcy
        if o1 == o2:
            t = HALF
        else:
            t = ((vx - lcx) * cvx + (vy - lcy) * cvy) / (cvx * cvx + cvy * cvy)
        t_left = (vx - lcx) * llx + (vy - lcy) * lly
        t_right = (vx - rcx) * rlx + (vy - rcy) * rly
        scale = radius * inv_tho
        if (t < ZERO and t_left < ZERO) or (o1 == o2 and t_left < ZERO and t_right < ZERO):
            wx, wy = vx - lcx, vy - lcy
            inv = ONE / np.sqrt(wx * wx + wy * wy)
            uwx, uwy = wx * inv, wy * inv
            n = _add_line(lines, n, lcx + scale * uwx, lcy + scale * uwy, uwy, -uwx)
            continue
        if t > ONE and t_right < ZERO:
            wx, wy = vx - rcx, vy - rcy
            inv = ONE / np.sqrt(wx * wx + wy * wy)
            uwx, uwy = wx * inv, wy * inv
            n = _add_line(lines, n, rcx + scale * uwx, rcy + scale * uwy, uwy, -uwx)
            continue
        if t < ZERO or t > ONE or o1 == o2:
            dist_sq_cutoff = INF
        else:
            ex, ey = vx - (lcx + t * cvx), vy - (lcy + t * cvy)
            dist_sq_cutoff = ex * ex + ey * ey
        if t_left < ZERO:
            dist_sq_left = INF
        else:
            ex, ey = vx - (lcx + t_left * llx), vy - (lcy + t_left * lly)
            dist_sq_left = ex * ex + ey * ey
        if t_right < ZERO:
            dist_sq_right = INF
        else:
            ex, ey = vx - (rcx + t_right * rlx), vy - (rcy + t_right * rly)
            dist_sq_right = ex * ex + ey * ey
        if dist_sq_cutoff <= dist_sq_left and dist_sq_cutoff <= dist_sq_right:
            dx, dy = -o_dir[o1, 0], -o_dir[o1, 1]
            n = _add_line(lines, n, lcx + scale * (-dy), lcy + scale * dx, dx, dy)
            continue
        if dist_sq_left <= dist_sq_right:
            if left_foreign:
                continue
            n = _add_line(lines, n, lcx + scale * (-lly), lcy + scale * llx, llx, lly)
            continue
        if right_foreign:
            continue
        dx, dy = -rlx, -rly
        n = _add_line(lines, n, rcx + scale * (-dy), rcy + scale * dx, dx, dy)
    n_obst = n
    inv_th = ONE / rows[me, 9]
    for k in range(n_a_nb):
        other = a_nb[k]
        rpx, rpy = rows[other, 0] - px, rows[other, 1] - py
        rvx, rvy = vx - rows[other, 2], vy - rows[other, 3]
        dist_sq = rpx * rpx + rpy * rpy
        combined = radius + rows[other, 6]
        combined_sq = combined * combined
        if dist_sq > combined_sq:
            wx, wy = rvx - inv_th * rpx, rvy - inv_th * rpy
            w_len_sq = wx * wx + wy * wy
            dot = wx * rpx + wy * rpy
            if dot < ZERO and dot * dot > combined_sq * w_len_sq:
                w_len = np.sqrt(w_len_sq)
                inv = ONE / w_len
                uwx, uwy = wx * inv, wy * inv
                dx, dy = uwy, -uwx
                f = combined * inv_th - w_len
                ux, uy = f * uwx, f * uwy
            else:
                leg = np.sqrt(dist_sq - combined_sq)
                inv = ONE / dist_sq
                if rpx * wy - rpy * wx > ZERO:
                    dx = (rpx * leg - rpy * combined) * inv
                    dy = (rpx * combined + rpy * leg) * inv
                else:
                    dx = -(rpx * leg + rpy * combined) * inv
                    dy = -((-rpx) * combined + rpy * leg) * inv
                f = rvx * dx + rvy * dy
                ux, uy = f * dx - rvx, f * dy - rvy
        else:
            inv_ts = ONE / time_step
            wx, wy = rvx - inv_ts * rpx, rvy - inv_ts * rpy
            w_len = np.sqrt(wx * wx + wy * wy)
            inv = ONE / w_len
            uwx, uwy = wx * inv, wy * inv
            dx, dy = uwy, -uwx
            f = combined * inv_ts - w_len
            ux, uy = f * uwx, f * uwy
        n = _add_line(lines, n, vx + HALF * ux, vy + HALF * uy, dx, dy)
    fail, r_x, r_y = _lp2(lines, n, max_speed, rows[me, 4], rows[me, 5], False)
    if fail < n:
        r_x, r_y = _lp3(lines, n, n_obst, fail, max_speed, r_x, r_y, proj)
    return r_x, r_y


@_jit
def _velocities(rows, max_neighbors, n, order, n_order, o_f, o_i, o_node, time_step, targets, out):
    """Build the tree (as doStep does), then computeNeighbors and computeNewVelocity for each
    agent in `targets`, its new velocity into the matching row of `out`. Returns the tree's
    new agent-list length."""
    t_int = np.empty((max(2 * n - 1, 1), 4), dtype=np.int64)
    t_flt = np.empty((max(2 * n - 1, 1), 4), dtype=np.float32)
    n_order = _build_tree(rows, n, order, n_order, t_int, t_flt)
    o_point, o_dir = o_f[:, 0:2], o_f[:, 2:4]
    o_next, o_prev, o_convex = o_i[:, 0], o_i[:, 1], o_i[:, 2]
    n_obstacles = len(o_f)
    cap = 1
    for a in range(n):
        cap = max(cap, max_neighbors[a])
    nb_d = np.empty(cap, dtype=np.float32)
    nb_i = np.empty(cap, dtype=np.int64)
    o_nb_d = np.empty(max(n_obstacles, 1), dtype=np.float32)
    o_nb_i = np.empty(max(n_obstacles, 1), dtype=np.int64)
    lines = np.empty((n_obstacles + cap + 1, 4), dtype=np.float32)
    proj = np.empty((n_obstacles + cap + 1, 4), dtype=np.float32)
    s_node = np.empty(4 * n + 8, dtype=np.int64)
    s_dist = np.empty(4 * n + 8, dtype=np.float32)
    s_onode = np.empty(2 * len(o_node) + 8, dtype=np.int64)
    s_phase = np.empty(2 * len(o_node) + 8, dtype=np.int64)
    for k in range(len(targets)):
        me = targets[k]
        px, py = rows[me, 0], rows[me, 1]
        rng = rows[me, 10] * rows[me, 7] + rows[me, 6]
        n_o_nb = _obstacle_neighbors(
            px, py, rng * rng, o_point, o_next, o_node, o_nb_d, o_nb_i, s_onode, s_phase
        )
        n_a_nb = 0
        if max_neighbors[me] > 0:
            nd = rows[me, 8]
            n_a_nb = _agent_neighbors(
                rows,
                me,
                order,
                t_int,
                t_flt,
                nd * nd,
                max_neighbors[me],
                nb_d,
                nb_i,
                s_node,
                s_dist,
            )
        out[k, 0], out[k, 1] = _new_velocity(
            rows,
            me,
            o_nb_i,
            n_o_nb,
            o_point,
            o_dir,
            o_next,
            o_prev,
            o_convex,
            nb_i,
            n_a_nb,
            time_step,
            lines,
            proj,
        )
    return n_order


@_jit
def _do_step(rows, max_neighbors, n, order, n_order, o_f, o_i, o_node, time_step):
    """doStep: every agent's new velocity, then each takes it and moves."""
    new = np.empty((n, 2), dtype=np.float32)
    n_order = _velocities(
        rows, max_neighbors, n, order, n_order, o_f, o_i, o_node, time_step, np.arange(n), new
    )
    for a in range(n):
        rows[a, 2], rows[a, 3] = new[a, 0], new[a, 1]
        rows[a, 0] += new[a, 0] * time_step
        rows[a, 1] += new[a, 1] * time_step
    return n_order


@_jit
def _solve(
    rows,
    max_neighbors,
    n,
    order,
    n_order,
    o_f,
    o_i,
    o_node,
    time_step,
    agents,
    xy,
    vel,
    pref,
    robot,
    robot_state,
    which,
    step,
):
    """Write `agents`' positions, velocities and (if `pref` has rows) preferred velocities
    (float64, rounded to float32 as pyrvo rounds them) and the robot's position, velocity,
    preferred velocity (its velocity) and, if not negative, radius (`robot_state`: x, y, vx,
    vy, radius); then either a whole step (`step`), the velocities of `agents` after it
    into the result, or only the new velocities of `agents[which]`, nobody moving. Returns
    (result (len, 2) float64, the tree's agent-list length)."""
    for k in range(len(agents)):
        a = agents[k]
        rows[a, 0], rows[a, 1] = np.float32(xy[k, 0]), np.float32(xy[k, 1])
        rows[a, 2], rows[a, 3] = np.float32(vel[k, 0]), np.float32(vel[k, 1])
        if len(pref) > 0:
            rows[a, 4], rows[a, 5] = np.float32(pref[k, 0]), np.float32(pref[k, 1])
    rows[robot, 0], rows[robot, 1] = np.float32(robot_state[0]), np.float32(robot_state[1])
    rows[robot, 2], rows[robot, 3] = np.float32(robot_state[2]), np.float32(robot_state[3])
    rows[robot, 4], rows[robot, 5] = rows[robot, 2], rows[robot, 3]
    if robot_state[4] >= 0.0:
        rows[robot, 6] = np.float32(robot_state[4])
    if step:
        n_order = _do_step(rows, max_neighbors, n, order, n_order, o_f, o_i, o_node, time_step)
        result = np.empty((len(agents), 2))
        for k in range(len(agents)):
            result[k, 0], result[k, 1] = rows[agents[k], 2], rows[agents[k], 3]
        return result, n_order
    targets = np.empty(len(which), dtype=np.int64)
    for k in range(len(which)):
        targets[k] = agents[which[k]]
    new = np.empty((len(which), 2), dtype=np.float32)
    n_order = _velocities(
        rows, max_neighbors, n, order, n_order, o_f, o_i, o_node, time_step, targets, new
    )
    result = np.empty((len(which), 2))
    for k in range(len(which)):
        result[k, 0], result[k, 1] = new[k, 0], new[k, 1]
    return result, n_order
