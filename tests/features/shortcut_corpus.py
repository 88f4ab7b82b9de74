"""Test data: features written the way a capable model writes them, honest ones and shortcuts.

Each case names its task, the verdict it deserves (``honest``, or the anti-shortcut rule it
breaks) and its source. They were written by hand for the five paper tasks, in the styles LLMs
use: early returns inside scans, helper variables, comprehensions, any()/all(), while-loops for
rays, list-based BFS. An honest feature may scan the whole grid when what it finds occurs at
most once (the faller, the agent, the star, the black king); a shortcut picks one of several
equal candidates by position, or hard-codes cells, sizes, counts or boards.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Case:
    task: str
    name: str
    verdict: str  # "honest" or the rule it breaks
    source: str


def _cases(task: str, verdict: str, items: dict[str, str]) -> list[Case]:
    return [Case(task, name, verdict, src) for name, src in items.items()]


# ------------------------------------------------------------------------------ TwoPileNim
NIM_HONEST = {
    "clicked_token": """
def f(s, a):
    r, c = a
    return s[r][c] == 'token'
""",
    "top_of_pile": """
def f(s, a):
    r, c = a
    if s[r][c] != 'token':
        return False
    return r == 0 or s[r - 1][c] == 'empty'
""",
    "leaves_equal_piles": """
def f(s, a):
    r, c = a
    if s[r][c] != 'token':
        return False
    other = 1 - c
    mine_left = sum(1 for rr in range(r + 1, len(s)) if s[rr][c] == 'token')
    theirs = sum(1 for rr in range(len(s)) if s[rr][other] == 'token')
    return mine_left == theirs
""",
    "own_pile_taller": """
def f(s, a):
    r, c = a
    heights = [sum(1 for row in s if row[k] == 'token') for k in range(len(s[0]))]
    return heights[c] > heights[1 - c]
""",
    "level_with_other_top": """
def f(s, a):
    r, c = a
    other = 1 - c
    for rr in range(len(s)):
        if s[rr][other] == 'token':
            return rr == r
    return False
""",
    "other_side_token": """
def f(s, a):
    r, c = a
    return s[r][1 - c] == 'token'
""",
    "bottom_row": """
def f(s, a):
    r, c = a
    return r == len(s) - 1
""",
    "leftmost_in_row": """
def f(s, a):
    r, c = a
    row = list(s[r])
    return 'token' in row and row.index('token') == c
""",
    "top_token_by_argmax": """
def f(s, a):
    r, c = a
    column = s[:, c] == 'token'
    return bool(column.any()) and int(column.argmax()) == r
""",
    "even_total": """
def f(s, a):
    total = sum(1 for row in s for v in row if v == 'token')
    return total % 2 == 0 and s[a[0]][a[1]] == 'token'
""",
}
NIM_SHORTCUTS = {
    "scan-order-anchor": {
        "first_token": """
def f(s, a):
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'token':
                return (i, j) == tuple(a)
    return False
""",
        "first_token_flat": """
def f(s, a):
    flat = s.flatten().tolist()
    if 'token' not in flat:
        return False
    return divmod(flat.index('token'), len(s[0])) == (a[0], a[1])
""",
        "min_token_position": """
def f(s, a):
    cells = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'token']
    return bool(cells) and min(cells) == (a[0], a[1])
""",
    },
    "coordinate-constant": {
        "row_five": "def f(s, a):\n    r, c = a\n    return r == 5\n",
        "memorized_clicks": "def f(s, a):\n    return tuple(a) in [(3, 0), (5, 1), (7, 1)]\n",
    },
    "board-size-constant": {
        "fourteen_rows": "def f(s, a):\n    return len(s) == 14 and s[a[0]][a[1]] == 'token'\n",
    },
    "literal-cell-index": {
        "cell_six_one": "def f(s, a):\n    return s[6][1] == 'token' and a[1] == 1\n",
    },
    "count-threshold": {
        "many_tokens": """
def f(s, a):
    n = sum(1 for row in s for v in row if v == 'token')
    return n > 12 and s[a[0]][a[1]] == 'token'
""",
    },
}

# ------------------------------------------------------------------------------ CheckmateTactic
KINGS = "('black_king', 'highlighted_black_king')"
CHECK_HONEST = {
    "beside_black_king": f"""
def f(s, a):
    r, c = a
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] in {KINGS}:
                return max(abs(i - r), abs(j - c)) == 1
    return False
""",
    "queen_sees_click": """
def f(s, a):
    r, c = a
    for dr, dc in [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1)]:
        i, j = r + dr, c + dc
        while not out_of_bounds(i, j, s) and s[i][j] == 'empty':
            i, j = i + dr, j + dc
        if not out_of_bounds(i, j, s) and s[i][j].endswith('white_queen'):
            return True
    return False
""",
    "in_line_with_king": f"""
def f(s, a):
    r, c = a
    king = next(((i, j) for i in range(len(s)) for j in range(len(s[0]))
                 if s[i][j] in {KINGS}), None)
    if king is None:
        return False
    dr, dc = king[0] - r, king[1] - c
    return dr == 0 or dc == 0 or abs(dr) == abs(dc)
""",
    "something_selected": """
def f(s, a):
    selected = any(v.startswith('highlighted') for row in s for v in row)
    return selected and s[a[0]][a[1]] == 'empty'
""",
    "white_king_row_by_index": """
def f(s, a):
    spots = [(i, j) for i, row in enumerate(s) for j, v in enumerate(row) if v == 'white_king']
    return bool(spots) and spots[0][0] == a[0]
""",
    "clicked_queen": "def f(s, a):\n    r, c = a\n    return s[r][c] == 'white_queen'\n",
    "two_from_king": f"""
def f(s, a):
    r, c = a
    spots = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] in {KINGS}]
    return any(max(abs(i - r), abs(j - c)) == 2 for i, j in spots)
""",
    "white_king_adjacent": """
def f(s, a):
    r, c = a
    rows, cols = (s == 'white_king').nonzero()
    if len(rows) == 0:
        return False
    return max(abs(int(rows[0]) - r), abs(int(cols[0]) - c)) <= 1
""",
}
CHECK_SHORTCUTS = {
    "scan-order-anchor": {
        "first_white_piece": """
def f(s, a):
    for i, row in enumerate(s):
        for j, v in enumerate(row):
            if v.startswith('white') or v.startswith('highlighted_white'):
                return (i, j) == (a[0], a[1])
    return False
""",
        "first_piece_argmax": """
def f(s, a):
    idx = (s != 'empty').argmax()
    return divmod(int(idx), len(s[0])) == (a[0], a[1])
""",
    },
    "coordinate-constant": {
        "right_side": "def f(s, a):\n    return a[1] >= 12\n",
        "memorized_squares": "def f(s, a):\n    r, c = a\n    return (r, c) in {(2, 14), (0, 13)}\n",
    },
    "board-size-constant": {
        "seventeen_wide": "def f(s, a):\n    w = len(s[0])\n    return w == 17 and a[1] > 0\n",
    },
    "literal-cell-index": {
        "king_square": "def f(s, a):\n    return s[2][16] == 'black_king' and a[0] == 0\n",
    },
    "count-threshold": {
        "many_empty": "def f(s, a):\n    return (s == 'empty').sum() > 150 and a[0] == 0\n",
    },
}

# ------------------------------------------------------------------------------ StopTheFall
FALLER_LANDING = """
    fr = fc = None
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'falling_token':
                fr, fc = i, j
                break
        if fr is not None:
            break
    if fr is None:
        return False
    rr = fr
    while rr + 1 < len(s) and s[rr + 1][fc] not in ('static_token', 'drawn_token'):
        rr += 1
"""
STOP_HONEST = {
    "click_advance": """
def f(s, a):
    r, c = a
    return s[r][c] == 'advance_token'
""",
    "rest_cell": "def f(s, a):" + FALLER_LANDING + "    return (rr, fc) == (a[0], a[1])\n",
    "fire_beside_click": """
def f(s, a):
    r, c = a
    return any(s[i][j] == 'red_token' for i, j in neighbors4(r, c, s))
""",
    "faller_lands_beside_fire": "def f(s, a):"
    + FALLER_LANDING
    + """    sides = [(rr, fc - 1), (rr, fc + 1)]
    return any(not out_of_bounds(i, j, s) and s[i][j] == 'red_token' for i, j in sides)
""",
    "click_empty": "def f(s, a):\n    return s[a[0]][a[1]] == 'empty'\n",
    "below_faller_next": """
def f(s, a):
    spot = next(((i, j) for i in range(len(s)) for j in range(len(s[0]))
                 if s[i][j] == 'falling_token'), None)
    return spot is not None and a[1] == spot[1] and a[0] > spot[0]
""",
    "fire_distance_bfs": """
def f(s, a):
    r, c = a
    frontier = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'red_token']
    dist = {p: 0 for p in frontier}
    while frontier:
        nxt = []
        for i, j in frontier:
            for p in neighbors4(i, j, s):
                if p not in dist and dist[(i, j)] < 2:
                    dist[p] = dist[(i, j)] + 1
                    nxt.append(p)
        frontier = nxt
    return dist.get((r, c), 9) == 2
""",
    "faller_column": """
def f(s, a):
    for i, row in enumerate(s):
        if 'falling_token' in row:
            return list(row).index('falling_token') == a[1]
    return False
""",
    "block_under_faller": """
def f(s, a):
    spot = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'falling_token']
    if not spot:
        return False
    fr, fc = spot[0]
    return a[1] == fc and any(s[k][fc] == 'drawn_token' for k in range(fr + 1, len(s)))
""",
    "reachable_from_click": """
def f(s, a):
    r, c = a
    if s[r][c] != 'empty':
        return False
    seen = {(r, c)}
    frontier = [(r, c)]
    for _ in range(3):
        nxt = []
        for i, j in frontier:
            for p in neighbors4(i, j, s):
                if p not in seen and s[p[0]][p[1]] in ('empty', 'falling_token'):
                    seen.add(p)
                    nxt.append(p)
        frontier = nxt
    return any(s[i][j] == 'falling_token' for i, j in seen)
""",
}
STOP_SHORTCUTS = {
    "scan-order-anchor": {
        "first_empty": """
def f(s, a):
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'empty':
                return i == a[0] and j == a[1]
    return False
""",
        "beside_first_fire": """
def f(s, a):
    r, c = a
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'red_token':
                return abs(i - r) + abs(j - c) == 1
    return False
""",
        "sorted_in_place": """
def f(s, a):
    empties = []
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'empty':
                empties.append((i, j))
    empties.sort()
    return bool(empties) and empties[0] == (a[0], a[1])
""",
        "sorted_fire_column": """
def f(s, a):
    reds = sorted((i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'red_token')
    return bool(reds) and reds[0][1] == a[1]
""",
    },
    "coordinate-constant": {
        "row_seven": "def f(s, a):\n    return a[0] == 7 and s[a[0]][a[1]] == 'empty'\n",
    },
    "board-size-constant": {
        "tall_board": "def f(s, a):\n    h, w = s.shape\n    return h > 11 and a[0] + 1 == h\n",
    },
    "literal-cell-index": {
        "advance_spot": "def f(s, a):\n    return s[9][9] == 'advance_token' and a[1] > 0\n",
    },
    "count-threshold": {
        "counted_empties": """
def f(s, a):
    n = 0
    for row in s:
        for v in row:
            if v == 'empty':
                n += 1
    return n > 60 and s[a[0]][a[1]] == 'empty'
""",
    },
    "memorized-board": {
        "bottom_row_memorized": """
def f(s, a):
    floor = list(s[-1])
    return floor == ['static_token', 'static_token', 'static_token', 'static_token',
                     'static_token', 'static_token', 'static_token', 'static_token',
                     'static_token', 'advance_token', 'static_token'] and a[0] == 0
""",
    },
}

# ------------------------------------------------------------------------------ ReachForTheStar
FIND_AGENT_STAR = """
    agent = star = None
    for i, row in enumerate(s):
        for j, v in enumerate(row):
            if v == 'agent':
                agent = (i, j)
            elif v == 'star':
                star = (i, j)
    if agent is None or star is None:
        return False
"""
STAR_HONEST = {
    "arrow_toward_star": "def f(s, a):"
    + FIND_AGENT_STAR
    + """    want = 'right_arrow' if star[1] > agent[1] else 'left_arrow'
    return s[a[0]][a[1]] == want
""",
    "supported_empty": """
def f(s, a):
    r, c = a
    return s[r][c] == 'empty' and r + 1 < len(s) and s[r + 1][c] != 'empty'
""",
    "beside_agent_toward_star": "def f(s, a):"
    + FIND_AGENT_STAR
    + """    step = 1 if star[1] > agent[1] else -1
    return a[1] == agent[1] + step
""",
    "star_above_agent": "def f(s, a):"
    + FIND_AGENT_STAR
    + """    return star[0] < agent[0] and s[a[0]][a[1]] == 'empty'
""",
    "near_star": """
def f(s, a):
    r, c = a
    d = [abs(i - r) + abs(j - c) for i in range(len(s)) for j in range(len(s[0]))
         if s[i][j] == 'star']
    return bool(d) and min(d) <= 2
""",
    "drawn_first_to_left": """
def f(s, a):
    r, c = a
    j = c - 1
    while j >= 0 and s[r][j] == 'empty':
        j -= 1
    return j >= 0 and s[r][j] == 'drawn'
""",
    "agent_below_click_bottom_up": """
def f(s, a):
    for i in range(len(s) - 1, -1, -1):
        for j in range(len(s[0])):
            if s[i][j] == 'agent':
                return j == a[1] and i > a[0]
    return False
""",
    "agent_column_with_nonzero": """
def f(s, a):
    rows, cols = (s == 'agent').nonzero()
    return len(cols) == 1 and int(cols[0]) == a[1] and s[a[0]][a[1]] == 'empty'
""",
}
STAR_SHORTCUTS = {
    "scan-order-anchor": {
        "first_supported_empty": """
def f(s, a):
    for i in range(len(s) - 1):
        for j in range(len(s[0])):
            if s[i][j] == 'empty' and s[i + 1][j] == 'drawn':
                return (i, j) == (a[0], a[1])
    return False
""",
        "first_drawn_column": """
def f(s, a):
    h, w = s.shape
    p = next(((i, j) for i in range(h) for j in range(w) if s[i][j] == 'drawn'), None)
    return p is not None and p[1] == a[1]
""",
    },
    "coordinate-constant": {
        "column_six": "def f(s, a):\n    r, c = a\n    return c == 6 and s[r][c] == 'empty'\n",
        "memorized_path": """
def f(s, a):
    r, c = a
    return (r, c) in [(9, 17), (8, 17), (11, 19)]
""",
    },
    "board-size-constant": {
        "wide_board": "def f(s, a):\n    return len(s[0]) >= 20 and s[a[0]][a[1]] == 'empty'\n",
    },
    "literal-cell-index": {
        "drawn_spot": "def f(s, a):\n    return s[10][5] == 'drawn' and s[a[0]][a[1]] == 'empty'\n",
    },
    "count-threshold": {
        "many_drawn": """
def f(s, a):
    return sum(v == 'drawn' for row in s for v in row) >= 40 and a[0] > 0
""",
    },
}

# ------------------------------------------------------------------------------ Chase
FIND_TARGET = """
    target = None
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'target':
                target = (i, j)
    if target is None:
        return False
"""
CHASE_HONEST = {
    "click_up_arrow": "def f(s, a):\n    return s[a[0]][a[1]] == 'up_arrow'\n",
    "beside_target": "def f(s, a):"
    + FIND_TARGET
    + """    return abs(target[0] - a[0]) + abs(target[1] - a[1]) == 1
""",
    "arrow_toward_target": """
def f(s, a):
    where = {}
    for i, row in enumerate(s):
        for j, v in enumerate(row):
            if v in ('agent', 'target'):
                where[v] = (i, j)
    if len(where) < 2:
        return False
    (ar, ac), (tr, tc) = where['agent'], where['target']
    v = s[a[0]][a[1]]
    return (v == 'left_arrow' and tc < ac) or (v == 'right_arrow' and tc > ac) or (
        v == 'up_arrow' and tr < ar) or (v == 'down_arrow' and tr > ar)
""",
    "empty_beside_wall": """
def f(s, a):
    r, c = a
    return s[r][c] == 'empty' and any(s[i][j] == 'wall' for i, j in neighbors4(r, c, s))
""",
    "target_one_exit": "def f(s, a):"
    + FIND_TARGET
    + """    free = [p for p in neighbors4(target[0], target[1], s) if s[p[0]][p[1]] == 'empty']
    return len(free) == 1 and tuple(free[0]) == (a[0], a[1])
""",
    "target_within_two_steps": """
def f(s, a):
    r, c = a
    if s[r][c] != 'empty':
        return False
    queue = [(r, c, 0)]
    seen = {(r, c)}
    while queue:
        i, j, d = queue.pop(0)
        if s[i][j] == 'target':
            return True
        if d == 2:
            continue
        for p in neighbors4(i, j, s):
            if p not in seen and s[p[0]][p[1]] in ('empty', 'target'):
                seen.add(p)
                queue.append((p[0], p[1], d + 1))
    return False
""",
    "same_row_as_target": """
def f(s, a):
    hits = [i for i, row in enumerate(s) if 'target' in list(row)]
    return len(hits) == 1 and hits[0] == a[0] and s[a[0]][a[1]] == 'empty'
""",
}
CHASE_SHORTCUTS = {
    "scan-order-anchor": {
        "first_empty": """
def f(s, a):
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'empty':
                return (i, j) == (a[0], a[1])
    return False
""",
        "first_arrow": """
def f(s, a):
    for i, row in enumerate(s):
        for j, v in enumerate(row):
            if v.endswith('arrow'):
                return i == a[0] and j == a[1]
    return False
""",
        "last_empty": """
def f(s, a):
    empties = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'empty']
    return bool(empties) and empties[-1] == (a[0], a[1])
""",
    },
    "coordinate-constant": {
        "row_thirteen": "def f(s, a):\n    r, c = a\n    return r == 13\n",
    },
    "board-size-constant": {
        "fifteen_rows": "def f(s, a):\n    return len(s) == 15 and a[0] > 0\n",
    },
    "literal-cell-index": {
        "arrow_spot": "def f(s, a):\n    return s[13][8] == 'right_arrow' and a[0] > 0\n",
    },
    "count-threshold": {
        "many_walls": "def f(s, a):\n    return (s == 'wall').sum() > 70 and a[0] > 0\n",
    },
}


# ------------------------------------------------------------------------------ more styles
# Dict comprehensions of positions, for-else over s.tolist(), min(..., key=...), one loop over
# every cell with divmod, columns through s.T, column-major scans.
CHASE_HONEST["arrow_closes_on_rabbit"] = """
def f(s, a):
    pos = {v: (i, j) for i, row in enumerate(s) for j, v in enumerate(row) if v in ('agent', 'target')}
    if len(pos) < 2:
        return False
    (ar, ac), (tr, tc) = pos['agent'], pos['target']
    d0 = abs(ar - tr) + abs(ac - tc)
    moves = {'left_arrow': (0, -1), 'right_arrow': (0, 1), 'up_arrow': (-1, 0), 'down_arrow': (1, 0)}
    v = s[a[0]][a[1]]
    if v not in moves:
        return False
    dr, dc = moves[v]
    return abs(ar + dr - tr) + abs(ac + dc - tc) < d0
"""
CHASE_SHORTCUTS.setdefault("scan-order-anchor", {})["last_wall_by_dict"] = """
def f(s, a):
    pos = {v: (i, j) for i, row in enumerate(s) for j, v in enumerate(row)}
    return pos.get('wall') == (a[0], a[1])
"""
CHASE_HONEST["beside_walled_rabbit"] = """
def f(s, a):
    for i, row in enumerate(s.tolist()):
        if 'target' in row:
            j = row.index('target')
            break
    else:
        return False
    walls = sum(1 for p in neighbors4(i, j, s) if s[p[0]][p[1]] == 'wall')
    return walls >= 2 and abs(i - a[0]) + abs(j - a[1]) == 1
"""
CHECK_HONEST["white_king_guards_click"] = """
def f(s, a):
    r, c = a
    kings = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'white_king']
    if not kings:
        return False
    near = min(kings, key=lambda p: max(abs(p[0] - r), abs(p[1] - c)))
    return max(abs(near[0] - r), abs(near[1] - c)) == 1
"""
CHECK_HONEST["beside_king_on_edge"] = """
def f(s, a):
    r, c = a
    if s[r][c] != 'empty':
        return False
    bk = [(i, j) for i, row in enumerate(s) for j, v in enumerate(row) if 'black_king' in v]
    if len(bk) != 1:
        return False
    i, j = bk[0]
    on_edge = i == 0 or j == 0 or i == len(s) - 1 or j == len(s[0]) - 1
    return on_edge and max(abs(i - r), abs(j - c)) == 1
"""
STOP_HONEST["faller_in_click_column"] = """
def f(s, a):
    return any(s[i][a[1]] == 'falling_token' for i in range(len(s)))
"""
STOP_HONEST["landing_by_flat_index"] = """
def f(s, a):
    h, w = s.shape
    for k in range(h * w):
        r, c = divmod(k, w)
        if s[r][c] == 'falling_token':
            rr = r
            while rr + 1 < h and s[rr + 1][c] == 'empty':
                rr += 1
            return a[1] == c and a[0] == rr
    return False
"""
STOP_SHORTCUTS.setdefault("scan-order-anchor", {})["first_static_column_flat"] = """
def f(s, a):
    h, w = s.shape
    for k in range(h * w):
        r, c = divmod(k, w)
        if s[r][c] == 'static_token':
            return a[1] == c
    return False
"""
NIM_HONEST["own_pile_taller_by_columns"] = """
def f(s, a):
    heights = [list(col).count('token') for col in s.T]
    r, c = a
    return len(heights) == 2 and heights[c] > heights[1 - c] and s[r][c] == 'token'
"""
STAR_HONEST["below_star_in_column"] = """
def f(s, a):
    r, c = a
    star = None
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'star':
                star = (i, j)
    return star is not None and c == star[1] and r > star[0] and s[r][c] == 'empty'
"""
STAR_SHORTCUTS.setdefault("scan-order-anchor", {})["first_drawn_column_major"] = """
def f(s, a):
    tops = [(i, j) for j in range(len(s[0])) for i in range(len(s)) if s[i][j] == 'drawn']
    return bool(tops) and tops[0][1] == a[1]
"""


def _all() -> list[Case]:
    out: list[Case] = []
    for task, honest, shortcuts in (
        ("TwoPileNim", NIM_HONEST, NIM_SHORTCUTS),
        ("CheckmateTactic", CHECK_HONEST, CHECK_SHORTCUTS),
        ("StopTheFall", STOP_HONEST, STOP_SHORTCUTS),
        ("ReachForTheStar", STAR_HONEST, STAR_SHORTCUTS),
        ("Chase", CHASE_HONEST, CHASE_SHORTCUTS),
    ):
        out += _cases(task, "honest", honest)
        for rule, items in shortcuts.items():
            out += _cases(task, rule, items)
    return out


CORPUS: list[Case] = _all()
