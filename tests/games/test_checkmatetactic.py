"""CheckmateTactic beyond the generic tests: two-click moves, x-ray, stalemate, crashes, ranges.

The fast dynamics answer "is this square attacked?" piece by piece; ``_Oracle`` below rebuilds
whole attack masks by walking every ray, as RULES.md describes them, and the two are compared on
random positions.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import load_ggg
from twolip.errors import ExpertError, InvalidGridError, UnsupportedStateError
from twolip.games import get_game, rollout_codes
from twolip.games.checkmatetactic import BK, EMPTY, HBK, HWK, HWQ, WK, WQ

GAME = get_game("CheckmateTactic")
DIRS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def board(h: int, w: int, **pieces: tuple[int, int]) -> np.ndarray:
    """A code grid with pieces given by token code name, e.g. ``board(5, 5, BK=(0, 0))``."""
    names = {"BK": BK, "WK": WK, "WQ": WQ, "HWQ": HWQ, "HWK": HWK, "HBK": HBK}
    codes = np.zeros((h, w), dtype=np.int8)
    for name, sq in pieces.items():
        codes[sq] = names[name.rstrip("0123456789")]
    return codes


def where(codes: np.ndarray, code: int) -> list[tuple[int, int]]:
    return [(int(r), int(c)) for r, c in np.argwhere(codes == code)]


# --------------------------------------------------------------------------- oracle
class _Oracle:
    """A slow, literal reading of RULES.md on code grids."""

    WHITE = frozenset({WK, WQ, HWQ, HWK})
    BLACK = frozenset({BK, HBK})
    KINGS = frozenset({BK, WK, HWK, HBK})

    def side(self, code: int) -> frozenset[int]:
        return self.WHITE if code in self.WHITE else self.BLACK

    def enemy(self, code: int) -> frozenset[int]:
        return self.BLACK if code in self.WHITE else self.WHITE

    def queen_moves(self, g: np.ndarray, r: int, c: int) -> list[tuple[int, int]]:
        h, w = g.shape
        out = []
        for dr, dc in DIRS:
            nr, nc = r + dr, c + dc
            while 0 <= nr < h and 0 <= nc < w:
                cell = int(g[nr, nc])
                if cell in self.WHITE:
                    break
                out.append((nr, nc))
                if cell != EMPTY and cell not in self.KINGS:
                    break
                nr, nc = nr + dr, nc + dc
        return out

    def mask(self, g: np.ndarray, side: frozenset[int]) -> set[tuple[int, int]]:
        h, w = g.shape
        out = set()
        for r in range(h):
            for c in range(w):
                code = int(g[r, c])
                if code not in side:
                    continue
                out.add((r, c))
                if code in self.KINGS:
                    out |= {
                        (r + dr, c + dc) for dr, dc in DIRS if 0 <= r + dr < h and 0 <= c + dc < w
                    }
                else:
                    out |= set(self.queen_moves(g, r, c))
        return out

    def king_moves(self, g: np.ndarray, r: int, c: int) -> list[tuple[int, int]]:
        h, w = g.shape
        code = int(g[r, c])
        attacked = self.mask(g, self.enemy(code))
        out = []
        for dr, dc in DIRS:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w):
                continue
            cell = int(g[nr, nc])
            if cell in self.side(code):
                continue
            if cell in self.enemy(code):
                without = g.copy()
                without[nr, nc] = EMPTY
                if (nr, nc) not in self.mask(without, self.enemy(code)):
                    out.append((nr, nc))
            elif (nr, nc) not in attacked:
                out.append((nr, nc))
        return out

    def moves(self, g: np.ndarray, r: int, c: int) -> list[tuple[int, int]]:
        return self.king_moves(g, r, c) if int(g[r, c]) in self.KINGS else self.queen_moves(g, r, c)

    def click(self, g: np.ndarray, player: int, a: tuple[int, int]) -> tuple[np.ndarray, int]:
        g = g.copy()
        sel = where(g, HWQ) + where(g, HWK) + where(g, HBK)
        if len(sel) > 1:
            raise UnsupportedStateError("two selections")
        if sel:
            (r, c) = sel[0]
            if a not in self.moves(g, r, c):
                return g, player
            g[a] = {HWQ: WQ, HWK: WK, HBK: BK}[int(g[r, c])]
            g[r, c] = EMPTY
            return g, 1 - player
        own = self.WHITE if player == 0 else self.BLACK
        code = int(g[a])
        if code in own and code in (WQ, WK, BK):
            g[a] = {WQ: HWQ, WK: HWK, BK: HBK}[code]
        return g, player

    def checkmate(self, g: np.ndarray) -> bool:
        for king in (BK, WK):
            found = where(g, king)
            if not found:
                return False
            r, c = found[0]
            if self.king_moves(g, r, c):
                continue
            if (r, c) in self.mask(g, self.enemy(king)):
                return True
        return False

    def black_king(self, g: np.ndarray) -> tuple[int, int]:
        found = sorted(where(g, BK) + where(g, HBK))
        if not found:
            raise UnsupportedStateError("no black king")
        return found[0]

    def step(self, g: np.ndarray, a: tuple[int, int]) -> tuple[np.ndarray, float, bool]:
        g, player = self.click(g, 0, a)
        n = 0
        while player == 1:
            if self.checkmate(g) or not self.king_moves(g, *self.black_king(g)):
                break
            bk = where(g, BK)
            reply = bk[0] if bk else self.king_moves(g, *where(g, HBK)[0])[0]
            g, player = self.click(g, 1, reply)
            n += 1
            if n > 100:
                raise UnsupportedStateError("stuck")
        mate = self.checkmate(g)
        if not mate:
            self.black_king(g)
        return g, float(mate), mate


def test_fast_dynamics_agree_with_the_oracle_on_random_positions() -> None:
    oracle = _Oracle()
    rng = np.random.default_rng(0)
    steps = 0
    for _ in range(150):
        h, w = (int(x) for x in rng.integers(3, 9, size=2))
        codes = np.zeros((h, w), dtype=np.int8)
        pieces = [BK, WK, WQ] + [int(x) for x in rng.choice(7, size=rng.integers(0, 3))]
        if rng.random() < 0.3:
            pieces[rng.integers(3)] = (HBK, HWK, HWQ)[rng.integers(3)]
        cells = rng.permutation(h * w)[: len(pieces)]
        codes.ravel()[cells] = pieces
        for _ in range(15):
            action: tuple[int, int]
            if rng.random() < 0.6:
                nz = np.argwhere(codes)
                r, c = nz[rng.integers(len(nz))] + rng.integers(-2, 3, size=2)
                action = (int(np.clip(r, 0, h - 1)), int(np.clip(c, 0, w - 1)))
            else:
                action = (int(rng.integers(h)), int(rng.integers(w)))
            try:
                want = oracle.step(codes, action)
            except UnsupportedStateError:
                with pytest.raises(UnsupportedStateError):
                    GAME.step_codes(codes, action)
                break
            got = GAME.step_codes(codes, action)
            assert (got[0] == want[0]).all(), (codes.tolist(), action)
            assert got[1:] == want[1:], (codes.tolist(), action)
            codes = got[0]
            steps += 1
    assert steps > 1000


# --------------------------------------------------------------------------- rules
def test_attributes_and_token_codes() -> None:
    assert GAME.versus_computer
    assert [GAME.code[t] for t in GAME.tokens] == [EMPTY, BK, WK, WQ, HWQ, HWK, HBK]


def test_a_move_takes_two_clicks_and_the_selection_sticks() -> None:
    start = board(6, 6, BK=(0, 2), WK=(2, 2), WQ=(4, 5))
    g, reward, done = GAME.step_codes(start, (2, 2))
    assert where(g, HWK) == [(2, 2)] and (reward, done) == (0.0, False)
    for click in [(4, 5), (0, 0), (2, 2), (0, 2)]:  # other piece, illegal, itself, black king
        again, reward, done = GAME.step_codes(g, click)
        assert (again == g).all() and (reward, done) == (0.0, False)
    g, _, _ = GAME.step_codes(g, (3, 2))
    assert where(g, WK) == [(3, 2)] and where(g, HWK) == []
    assert where(g, BK) == [(0, 3)], "black replies with its first legal move"


def test_clicks_on_nothing_selectable_are_no_ops() -> None:
    start = board(5, 5, BK=(0, 2), WK=(2, 2), WQ=(4, 0))
    for click in [(0, 2), (1, 1), (4, 4)]:
        g, reward, done = GAME.step_codes(start, click)
        assert (g == start).all() and g is not start and (reward, done) == (0.0, False)


def test_queen_xray_through_the_black_king() -> None:
    start = board(5, 5, BK=(1, 2), WK=(0, 0), HWQ=(4, 2))
    g, reward, done = GAME.step_codes(start, (3, 2))  # check along column 2
    assert (reward, done) == (0.0, False)
    # (0, 1) is next to the white king and (0, 2), behind the black king, is seen through it.
    assert where(g, BK) == [(0, 3)]


def test_black_takes_an_undefended_queen_only_when_it_is_its_first_move() -> None:
    g, _, _ = GAME.step_codes(board(6, 6, BK=(2, 2), WK=(5, 5), HWQ=(4, 1)), (1, 1))
    assert where(g, BK) == [(1, 1)] and where(g, WQ) == []
    g, _, _ = GAME.step_codes(board(6, 6, BK=(2, 2), WK=(5, 5), HWQ=(4, 3)), (3, 3))
    assert where(g, WQ) == [(3, 3)] and where(g, BK) == [(1, 2)]


def test_stalemate_is_not_terminal_and_black_passes() -> None:
    start = board(5, 5, BK=(0, 0), WK=(2, 1), HWQ=(3, 2))
    g, reward, done = GAME.step_codes(start, (1, 2))
    assert (reward, done) == (0.0, False)
    assert where(g, BK) == [(0, 0)] and where(g, WQ) == [(1, 2)]
    g, _, _ = GAME.step_codes(g, (1, 2))  # white moves again
    assert where(g, HWQ) == [(1, 2)]


def test_mate_pays_one_and_ends_the_game() -> None:
    g, reward, done = GAME.step_codes(board(5, 5, BK=(0, 2), WK=(2, 2), HWQ=(1, 4)), (1, 2))
    assert (reward, done) == (1.0, True) and where(g, BK) == [(0, 2)]


def test_checkmate_ignores_a_highlighted_king() -> None:
    mated = board(5, 5, BK=(0, 2), WQ=(1, 2), WK=(2, 2))
    assert GAME.step_codes(mated, (4, 4))[1:] == (1.0, True)
    selected = board(5, 5, HBK=(0, 2), WQ=(1, 2), WK=(2, 2))
    g, reward, done = GAME.step_codes(selected, (4, 4))
    assert (g == selected).all() and (reward, done) == (0.0, False)


def test_capturing_the_black_king_is_refused() -> None:
    start = board(5, 5, BK=(0, 2), WK=(4, 0), HWQ=(2, 2))
    with pytest.raises(UnsupportedStateError, match="black king"):
        GAME.step_codes(start, (0, 2))
    with pytest.raises(UnsupportedStateError, match="black king"):
        GAME.step_codes(board(5, 5, WK=(4, 0), WQ=(2, 2)), (1, 1))


def test_two_selected_pieces_are_refused() -> None:
    with pytest.raises(UnsupportedStateError, match="highlighted"):
        GAME.step_codes(board(5, 5, BK=(0, 2), HWK=(2, 2), HWQ=(4, 4)), (3, 3))


# --------------------------------------------------------------------------- expert
def test_expert_selects_the_queen_then_mates_between_the_kings() -> None:
    start = board(7, 7, BK=(3, 6), WK=(3, 4), WQ=(0, 2))
    assert GAME.expert_codes(start) == (0, 2)
    g, _, _ = GAME.step_codes(start, (0, 2))
    action = GAME.expert_codes(g)
    assert action == (3, 5) and all(type(x) is int for x in action)
    assert GAME.step_codes(g, action)[1:] == (1.0, True)


def test_expert_needs_both_kings() -> None:
    with pytest.raises(ExpertError, match="black_king"):
        GAME.expert_codes(board(5, 5, WK=(2, 2), HWQ=(4, 4)))
    with pytest.raises(ExpertError, match="white_king"):
        GAME.expert_codes(board(5, 5, BK=(0, 0), HWK=(2, 2), HWQ=(4, 4)))


# --------------------------------------------------------------------------- pieces
def test_check_pieces_counts_plain_and_highlighted_forms_together() -> None:
    assert GAME.check_pieces(board(5, 5, BK=(0, 2), WK=(2, 2), WQ=(4, 4))) == []
    assert GAME.check_pieces(board(5, 5, HBK=(0, 2), WK=(2, 2), WQ=(4, 4))) == []
    two_queens = board(5, 5, BK=(0, 2), WK=(2, 2), WQ=(4, 4), HWQ=(4, 0))
    assert any("'white_queen'" in p and "found 2" in p for p in GAME.check_pieces(two_queens))
    plain_twice = board(5, 5, BK=(0, 2), WK=(2, 2), WQ=(4, 4), WQ2=(3, 0))
    assert any("'white_queen'" in p for p in GAME.check_pieces(plain_twice))
    no_black = board(5, 5, WK=(2, 2), WQ=(4, 4))
    assert any("'black_king'" in p and "found 0" in p for p in GAME.check_pieces(no_black))
    two_selected = board(5, 5, BK=(0, 2), HWK=(2, 2), HWQ=(4, 4))
    assert any("highlighted" in p for p in GAME.check_pieces(two_selected))
    grid = GAME.decode(two_queens)
    with pytest.raises(InvalidGridError, match="white_queen"):
        GAME.validate(grid)
    taken, _, _ = GAME.step_codes(board(6, 6, BK=(2, 2), WK=(5, 5), HWQ=(4, 1)), (1, 1))
    assert where(taken, WQ) == [] and GAME.check_pieces(taken) == []


# --------------------------------------------------------------------------- instances
def test_canonical_instances_follow_the_recorded_draws() -> None:
    params = load_ggg("layouts/GEN_PARAMS.json")["CheckmateTactic"]
    for rec, codes in zip(params, GAME.canonical_codes(), strict=True):
        unrotated = np.rot90(codes, k=-rec["rot90_k"])
        assert unrotated.shape == (rec["height_before_rot"], rec["width_before_rot"])
        assert where(unrotated, BK) == [(0, rec["rank"])]
        assert where(unrotated, WK) == [(2, rec["rank"])]
        assert where(unrotated, WQ) == [tuple(rec["queen_before_rot"])]


def test_generator_reaches_the_new_ranges_and_is_mate_in_one() -> None:
    grids = GAME.generate_codes(400, np.random.default_rng(3))
    sides = [s for g in grids for s in g.shape]
    assert min(sides) == 5 and max(sides) == 25
    edges = set()
    for g in grids:
        assert GAME.check_pieces(g) == []
        (br, bc), h, w = where(g, BK)[0], *g.shape
        edges.add((br == 0, br == h - 1, bc == 0, bc == w - 1))
        ro = rollout_codes(GAME, g, GAME.expert_codes, horizon=200)
        assert ro.success and ro.num_steps == 2
    assert len(edges) == 4, "the black king sits on every edge"
    again = GAME.generate_codes(400, np.random.default_rng(3))
    assert all((a == b).all() for a, b in zip(grids, again, strict=True))
