"""Test data: scripted LLM libraries of relational features, one per paper task.

Written by hand the way a capable model writes features from the rules in the prompt (scans
that find the one agent, faller or king, rays, column walks, counts); the plumbing tests in
``test_llm_plumbing_e2e.py`` send each as the loopback server's reply. StopTheFall's library is
the five features named in ``SCENARIO``, taken from the shortcut corpus.
"""

from __future__ import annotations

from tests.features.shortcut_corpus import CORPUS

SCENARIO = (
    "click_advance",
    "rest_cell",
    "fire_beside_click",
    "faller_lands_beside_fire",
    "click_empty",
)
"""The StopTheFall library: click the advance token; the cell where the faller comes to
rest; fire beside the click; the faller would land beside fire; the click is empty."""

LIBRARIES: dict[str, dict[str, str]] = {}
LIBRARIES["TwoPileNim"] = {
    "clicked_token": """
def f(s, a):
    r, c = a
    return s[r][c] == 'token'
""",
    "top_of_pile": """
def f(s, a):
    r, c = a
    return s[r][c] == 'token' and (r == 0 or s[r - 1][c] == 'empty')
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
    "piles_equal": """
def f(s, a):
    heights = [sum(1 for row in s if row[k] == 'token') for k in range(len(s[0]))]
    return len(set(heights)) == 1
""",
    "left_pile": "def f(s, a):\n    return a[1] == 0\n",
}
LIBRARIES["CheckmateTactic"] = {
    "clicked_queen": "def f(s, a):\n    r, c = a\n    return s[r][c] == 'white_queen'\n",
    "between_kings": """
def f(s, a):
    kings = {}
    for i, row in enumerate(s):
        for j, v in enumerate(row):
            if v.endswith('king'):
                kings[v.replace('highlighted_', '')] = (i, j)
    if len(kings) < 2:
        return False
    (br, bc), (wr, wc) = kings['black_king'], kings['white_king']
    return (a[0], a[1]) == ((br + wr) // 2, (bc + wc) // 2)
""",
    "queen_selected": """
def f(s, a):
    return any(v == 'highlighted_white_queen' for row in s for v in row)
""",
    "click_empty": "def f(s, a):\n    return s[a[0]][a[1]] == 'empty'\n",
    "beside_black_king": """
def f(s, a):
    r, c = a
    for i in range(len(s)):
        for j in range(len(s[0])):
            if s[i][j] in ('black_king', 'highlighted_black_king'):
                return max(abs(i - r), abs(j - c)) == 1
    return False
""",
}
FIND = """
    spots = {}
    for name in ('agent', 'star'):
        rows, cols = (s == name).nonzero()
        if len(rows) != 1:
            return False
        spots[name] = (int(rows[0]), int(cols[0]))
    agent, star = spots['agent'], spots['star']
"""
STAIR = """
    step = -1 if agent[1] <= star[1] else 1
    sr, sc = star[0] + 1, star[1]
    nxt = None
    while (sc > agent[1] if step < 0 else sc < agent[1]) and sr + 2 < len(s):
        if s[sr][sc] != 'drawn':
            nxt = (sr, sc)
            break
        sr, sc = sr + 1, sc + step
"""
LIBRARIES["ReachForTheStar"] = {
    "arrow_toward_star": "def f(s, a):\n    if not s[a[0]][a[1]].endswith('arrow'):\n        return False"
    + FIND
    + """    want = 'right_arrow' if agent[1] <= star[1] else 'left_arrow'
    return s[a[0]][a[1]] == want
""",
    "arrow_away_from_star": "def f(s, a):\n    if not s[a[0]][a[1]].endswith('arrow'):\n        return False"
    + FIND
    + """    want = 'left_arrow' if agent[1] <= star[1] else 'right_arrow'
    return s[a[0]][a[1]] == want
""",
    "no_room_for_stairs": "def f(s, a):"
    + FIND
    + """    return abs(agent[1] - star[1]) < agent[0] - star[0]
""",
    "next_stair_cell": "def f(s, a):"
    + FIND
    + STAIR
    + """    return nxt == (a[0], a[1])
""",
    "stairs_complete": "def f(s, a):"
    + FIND
    + STAIR
    + """    return nxt is None
""",
    "supported_empty": """
def f(s, a):
    r, c = a
    return s[r][c] == 'empty' and r + 1 < len(s) and s[r + 1][c] != 'empty'
""",
}
CORNER = """
    found = []
    for name in ('target', 'agent'):
        rows, cols = (s == name).nonzero()
        if len(rows) != 1:
            return False
        found.append((int(rows[0]), int(cols[0])))
    rabbit, agent = found
    tr, tc = rabbit

    def wall(i, j):
        return not out_of_bounds(i, j, s) and s[i][j] == 'wall'

    vertical = -1 if wall(tr - 1, tc) else (1 if wall(tr + 1, tc) else 0)
    side = -1 if wall(tr, tc - 1) else (1 if wall(tr, tc + 1) else 0)
"""
LIBRARIES["Chase"] = {
    "click_wall": "def f(s, a):\n    return s[a[0]][a[1]] == 'wall'\n",
    "rabbit_cornered": "def f(s, a):" + CORNER + "    return vertical != 0 and side != 0\n",
    "draw_beside_cornered_rabbit": "def f(s, a):\n    if s[a[0]][a[1]] != 'empty':\n        return False"
    + CORNER
    + """    if vertical == 0 or side == 0:
        return False
    return (a[0], a[1]) == (tr, tc - side) and s[a[0]][a[1]] == 'empty'
""",
    "rabbit_sealed": "def f(s, a):"
    + CORNER
    + """    if vertical == 0 or side == 0:
        return False
    return s[tr][tc - side] != 'empty'
""",
    "horizontal_arrow_toward_corner": "def f(s, a):\n    if s[a[0]][a[1]] not in ('left_arrow', 'right_arrow'):\n        return False"
    + CORNER
    + """    if side == 0:
        return False
    want = 'left_arrow' if side < 0 else 'right_arrow'
    free = not out_of_bounds(agent[0], agent[1] + side, s) and s[agent[0]][agent[1] + side] == 'empty'
    return s[a[0]][a[1]] == want and free
""",
    "vertical_arrow_toward_corner": "def f(s, a):\n    if s[a[0]][a[1]] not in ('up_arrow', 'down_arrow'):\n        return False"
    + CORNER
    + """    if vertical == 0:
        return False
    want = 'up_arrow' if vertical < 0 else 'down_arrow'
    return s[a[0]][a[1]] == want
""",
}

# No canonical ReachForTheStar instance needs the expert's back-off move (the staircase does not
# fit, so it walks away from the star first), but 17 of 100 generated ones do: only a feature
# that states it in terms of room can carry it from the demonstrations to those instances.
LIBRARIES["ReachForTheStar"]["progress_arrow"] = (
    "def f(s, a):\n    if not s[a[0]][a[1]].endswith('arrow'):\n        return False"
    + FIND
    + STAIR
    + """    if abs(agent[1] - star[1]) < agent[0] - star[0]:
        want = 'left_arrow' if agent[1] <= star[1] else 'right_arrow'
    elif nxt is None:
        want = 'right_arrow' if agent[1] <= star[1] else 'left_arrow'
    else:
        return False
    return s[a[0]][a[1]] == want
"""
)

LIBRARIES["StopTheFall"] = {
    c.name: c.source for n in SCENARIO for c in CORPUS if c.task == "StopTheFall" and c.name == n
}
