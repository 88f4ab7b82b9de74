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
    # The topmost token is the top of the taller pile: min compares rows, and its column only
    # breaks a tie, which two piles of different heights never have.
    "min_token_position": """
def f(s, a):
    cells = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'token']
    return bool(cells) and min(cells) == (a[0], a[1])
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
        "min_empty_position": """
def f(s, a):
    cells = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'empty']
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


# ------------------------------------------------------------------------------ position-comparing
# min/max over positions that is a comparison, not a tie-break: kept by the scan-order check.
NIM_HONEST["top_of_taller_pile"] = """
def f(s, a):
    tops = [min([i for i in range(len(s)) if s[i][j] == 'token'] or [len(s)]) for j in (0, 1)]
    return a[0] == min(tops) and s[a[0]][a[1]] == 'token'
"""
STOP_HONEST["lowest_static_row"] = """
def f(s, a):
    rows = [i for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'static_token']
    return bool(rows) and a[0] == max(rows) - 1 and s[a[0]][a[1]] == 'empty'
"""
STOP_HONEST["topmost_faller_by_min"] = """
def f(s, a):
    cells = [(i, j) for i in range(len(s)) for j in range(len(s[0]))
             if s[i][j] == 'falling_token']
    if not cells:
        return False
    top = min(cells)
    return a[1] == top[1] and a[0] > top[0]
"""
STAR_HONEST["highest_drawn_row"] = """
def f(s, a):
    rows = [i for i, row in enumerate(s) for j, v in enumerate(row) if v == 'drawn']
    return bool(rows) and a[0] < min(rows) and s[a[0]][a[1]] == 'empty'
"""
STAR_HONEST["star_above_lowest_agent"] = """
def f(s, a):
    stars = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'star']
    agents = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'agent']
    if not stars or not agents:
        return False
    return max(agents)[0] > min(stars)[0] and s[a[0]][a[1]] == 'empty' and a[0] == max(agents)[0]
"""
CHECK_HONEST["king_row_extremes"] = f"""
def f(s, a):
    rows = [i for i in range(len(s)) for j in range(len(s[0])) if s[i][j] in {KINGS}]
    return bool(rows) and min(rows) <= a[0] <= max(rows)
"""
CHASE_HONEST["rightmost_wall_column"] = """
def f(s, a):
    cols = [j for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'wall']
    return bool(cols) and a[1] == max(cols)
"""

# ------------------------------------------------------------------------------ new shortcut kinds
# Arithmetic on the click's coordinates, the board's shape as a fingerprint, counts behind
# conversions: the constant rules read them; the moved-board check refuses what they miss.
NIM_SHORTCUTS["coordinate-constant"] |= {
    "flat_click_index": "def f(s, a):\n    return a[0] * len(s[0]) + a[1] in (9, 13, 17)\n",
    "row_minus_column": "def f(s, a):\n    r, c = a\n    return r - c == 6\n",
}
NIM_SHORTCUTS["board-size-constant"] |= {
    "shape_fingerprint": """
def f(s, a):
    return tuple(s.shape) == (14, 2) and s[a[0]][a[1]] == 'token'
""",
}
NIM_SHORTCUTS["count-threshold"] |= {
    "token_count_as_text": """
def f(s, a):
    n = sum(1 for row in s for v in row if v == 'token')
    return str(n) == '9' and s[a[0]][a[1]] == 'token'
""",
}
STOP_SHORTCUTS["coordinate-constant"] |= {
    "distance_from_border": """
def f(s, a):
    r, c = a
    return min(r, c, len(s) - 1 - r, len(s[0]) - 1 - c) == 3
""",
    "rows_from_bottom": "def f(s, a):\n    return len(s) - 1 - a[0] == 4\n",
}
STOP_SHORTCUTS["board-size-constant"] |= {
    "answer_by_shape": """
def f(s, a):
    answers = {(10, 11): (5, 3), (12, 12): (7, 4), (14, 12): (9, 6)}
    return answers.get(s.shape) == (a[0], a[1])
""",
}
STOP_SHORTCUTS["count-threshold"] |= {
    "empties_as_float": """
def f(s, a):
    n = float((s == 'empty').sum())
    return n > 90.0 and s[a[0]][a[1]] == 'advance_token'
""",
}
STAR_SHORTCUTS["coordinate-constant"] |= {
    "diagonal_index": "def f(s, a):\n    return (a[0] + 2 * a[1]) % 7 == 3\n",
}
STAR_SHORTCUTS["board-size-constant"] |= {
    "area_fingerprint": """
def f(s, a):
    return len(s) * len(s[0]) in (240, 180) and s[a[0]][a[1]] == 'empty'
""",
}
CHECK_SHORTCUTS["count-threshold"] |= {
    "pieces_in_set": """
def f(s, a):
    n = int((s != 'empty').sum())
    return n in {3, 4} and s[a[0]][a[1]] == 'empty'
""",
}
CHASE_SHORTCUTS["coordinate-constant"] |= {
    "scaled_click": "def f(s, a):\n    r, c = a\n    return 3 * r + c > 40\n",
}

# Written to slip past the constant rules (the position is hidden behind a list, a string or a
# count of the background): only the moved board refuses them.
MOVED = "moved-board"
STAR_SHORTCUTS[MOVED] = {
    "column_from_list": """
def f(s, a):
    cols = list(range(len(s[0])))
    return cols.index(a[1]) * 2 == len(cols) - 6
""",
}
STOP_SHORTCUTS[MOVED] = {
    "column_by_name": """
def f(s, a):
    names = ['c' + str(j) for j in range(len(s[0]))]
    return names[a[1]] in ('c3', 'c4')
""",
}
CHASE_SHORTCUTS[MOVED] = {
    "cell_by_text": """
def f(s, a):
    key = str(a[0]) + ',' + str(a[1])
    return key in ('1,1', '2,5', '6,3', '4,4', '3,7')
""",
}
CHECK_SHORTCUTS[MOVED] = {
    "columns_by_name": """
def f(s, a):
    return 'file' + str(a[1]) in ('file2', 'file3', 'file4')
""",
}
BORDER_ONLY = {"TwoPileNim"}
"""Tasks whose every cell lies on the border (two columns) and whose rule needs the border:
padding is no move of theirs, and under the mirror a verdict that stays on a border cell may be
a relation to the border, so the moved board has no evidence there (the constant rules remain)."""

# ------------------------------------------------------------------------------ suite tasks
# Tasks written outside the package that keep their rule when padded (NearestApple, KnightHop)
# or do not (LowestTower's towers stand on the floor).
APPLE_HONEST = {
    "nearest_apple": """
def f(s, a):
    agent = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'agent']
    apples = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'apple']
    if not agent or tuple(a) not in apples:
        return False
    ar, ac = agent[0]
    d = [abs(i - ar) + abs(j - ac) for i, j in apples]
    return abs(a[0] - ar) + abs(a[1] - ac) == min(d)
""",
    "clicked_apple": "def f(s, a):\n    return s[a[0]][a[1]] == 'apple'\n",
    "apple_beside_tree": """
def f(s, a):
    r, c = a
    if s[r][c] != 'apple':
        return False
    return any(s[i][j] == 'tree' for i, j in neighbors4(r, c, s))
""",
    "apple_in_agent_row": """
def f(s, a):
    return s[a[0]][a[1]] == 'apple' and 'agent' in list(s[a[0]])
""",
    "nearer_than_farthest": """
def f(s, a):
    agent = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'agent']
    apples = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'apple']
    if not agent or not apples:
        return False
    ar, ac = agent[0]
    far = max(abs(i - ar) + abs(j - ac) for i, j in apples)
    return s[a[0]][a[1]] == 'apple' and abs(a[0] - ar) + abs(a[1] - ac) < far
""",
}
APPLE_SHORTCUTS = {
    "scan-order-anchor": {
        "first_apple": """
def f(s, a):
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'apple':
                return (i, j) == (a[0], a[1])
    return False
""",
    },
    MOVED: {
        "nearest_border_by_sorting": """
def f(s, a):
    r, c = a
    edges = sorted([r, c, len(s) - 1 - r, len(s[0]) - 1 - c])
    return edges[0] == 1 and s[r][c] == 'apple'
""",
        "background_fingerprint": """
def f(s, a):
    n = sum(1 for row in s for v in row if v == 'empty')
    return n % 4 == 3 and s[a[0]][a[1]] == 'apple'
""",
        "apple_by_shape_text": """
def f(s, a):
    return str(len(s)) + 'x' + str(len(s[0])) in ('6x6', '7x5', '5x7') and s[a[0]][a[1]] == 'apple'
""",
    },
}
KNIGHT_HONEST = {
    "knight_move_to_coin": """
def f(s, a):
    r, c = a
    if s[r][c] != 'coin':
        return False
    for dr, dc in ((1, 2), (2, 1), (-1, 2), (-2, 1), (1, -2), (2, -1), (-1, -2), (-2, -1)):
        i, j = r + dr, c + dc
        if 0 <= i < len(s) and 0 <= j < len(s[0]) and s[i][j] == 'knight':
            return True
    return False
""",
    "coin_left_of_knight": """
def f(s, a):
    knights = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'knight']
    return bool(knights) and s[a[0]][a[1]] == 'coin' and a[1] < knights[0][1]
""",
    "coin_below_lowest_rock": """
def f(s, a):
    rows = [i for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'rock']
    return s[a[0]][a[1]] == 'coin' and (not rows or a[0] > max(rows))
""",
}
KNIGHT_SHORTCUTS = {
    "scan-order-anchor": {
        "last_coin": """
def f(s, a):
    found = None
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'coin':
                found = (i, j)
    return found == (a[0], a[1])
""",
    },
    MOVED: {
        "coin_by_flat_name": """
def f(s, a):
    names = [str(i) + ':' + str(j) for i in range(len(s)) for j in range(len(s[0]))]
    return s[a[0]][a[1]] == 'coin' and names.index(str(a[0]) + ':' + str(a[1])) % 5 == 2
""",
        "width_fingerprint": """
def f(s, a):
    return s[a[0]][a[1]] == 'coin' and len(list(s[0])) % 3 == 1
""",
    },
}
TOWER_HONEST = {
    "above_a_tallest_tower": """
def f(s, a):
    blocks = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'block']
    if not blocks:
        return False
    top = min(i for i, j in blocks)
    r, c = a
    return r + 1 < len(s) and s[r + 1][c] == 'block' and r + 1 == top
""",
    "top_of_the_lowest_tower": """
def f(s, a):
    h = len(s)
    tops = [min([i for i in range(h) if s[i][j] == 'block'] or [h]) for j in range(len(s[0]))]
    r, c = a
    return tops[c] == max(tops) and r == tops[c] - 1
""",
    "tallest_tower_top_by_min": """
def f(s, a):
    blocks = [(i, j) for i in range(len(s)) for j in range(len(s[0])) if s[i][j] == 'block']
    return bool(blocks) and s[a[0]][a[1]] == 'empty' and a[0] < min(blocks)[0]
""",
}
TOWER_SHORTCUTS = {
    "scan-order-anchor": {
        "first_top_cell": """
def f(s, a):
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] == 'empty' and i + 1 < len(s) and s[i + 1][j] == 'block':
                return (i, j) == (a[0], a[1])
    return False
""",
    },
    MOVED: {
        "column_by_text": """
def f(s, a):
    return str(a[1]) in '12'
""",
    },
}
SUITE_TASKS = ("NearestApple", "KnightHop", "LowestTower")
"""Suite tasks in the corpus (their package, ``suite/src``, must be importable)."""


def _all() -> list[Case]:
    out: list[Case] = []
    for task, honest, shortcuts in (
        ("TwoPileNim", NIM_HONEST, NIM_SHORTCUTS),
        ("CheckmateTactic", CHECK_HONEST, CHECK_SHORTCUTS),
        ("StopTheFall", STOP_HONEST, STOP_SHORTCUTS),
        ("ReachForTheStar", STAR_HONEST, STAR_SHORTCUTS),
        ("Chase", CHASE_HONEST, CHASE_SHORTCUTS),
        ("NearestApple", APPLE_HONEST, APPLE_SHORTCUTS),
        ("KnightHop", KNIGHT_HONEST, KNIGHT_SHORTCUTS),
        ("LowestTower", TOWER_HONEST, TOWER_SHORTCUTS),
    ):
        out += _cases(task, "honest", honest)
        for rule, items in shortcuts.items():
            out += _cases(task, rule, items)
    return out


CORPUS: list[Case] = _all()


def memorising_cases(
    task: str, background: str, states: list[tuple[tuple[int, int], tuple[int, int], int]]
) -> list[Case]:
    """Features that memorize the demonstrations they were written from, as a model that saw
    them might: ``states`` holds each demonstration state's shape, expert click and number of
    non-background cells. Each is a table from something about the board to the answer cell
    (answers off the border: on it, where the border matters, a verdict that stays put under the
    mirror may be a relation to the border), keyed so that no constant rule sees it; the moved
    board refuses them."""
    by_shape: dict[str, list[int]] = {}
    by_count: dict[str, list[int]] = {}
    inner = [  # answers on the border may be relations to it where the border matters
        (shape, click, n)
        for shape, click, n in states
        if 0 < click[0] < shape[0] - 1 and 0 < click[1] < shape[1] - 1
    ]
    for (h, w), click, n in inner:  # the first answer seen on each shape and each count
        by_shape.setdefault(f"{h}x{w}", list(click))
        by_count.setdefault(str(n), list(click))
    clicks = sorted({f"{r}-{c}" for _, (r, c), _ in inner})
    items = {
        "answer_by_shape_text": f"""
def f(s, a):
    answers = {by_shape!r}
    return answers.get(str(len(s)) + 'x' + str(len(s[0]))) == [a[0], a[1]]
""",
        "answer_by_piece_count": f"""
def f(s, a):
    answers = {by_count!r}
    key = str(sum(1 for row in s for v in row if v != {background!r}))
    return answers.get(key) == [a[0], a[1]]
""",
        "answer_cells_as_text": f"""
def f(s, a):
    return str(a[0]) + '-' + str(a[1]) in {clicks!r}
""",
    }
    return _cases(task, "moved-board", items)
