"""Issue 26: Board.cell_of of one point (a fast scalar path) equals the vectorised path on
the same point, cell edges, far-off points and clipping included."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mpctrack.games.board import Board

coord = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(cx=coord, cy=coord, cell=st.sampled_from([1.0, 2.5, 3.3, 5.0, 7.25]),
       nx=st.integers(2, 12), ny=st.integers(2, 12), dx=st.floats(-80, 80),
       dy=st.floats(-80, 80), snap=st.booleans(), clip=st.booleans())
def test_one_point_equals_the_vectorised_path(cx: float, cy: float, cell: float, nx: int,
                                              ny: int, dx: float, dy: float, snap: bool,
                                              clip: bool) -> None:
    board = Board.around(np.array([cx, cy]), cell, nx, ny)
    p = board.centre + np.array([dx, dy])
    if snap:  # exactly on a cell edge
        p = board.origin + np.round(np.array([dx, dy]) / 10) * cell
    got = board.cell_of(p, clip)
    assert type(got) is int
    assert got == int(board.cell_of(p[None], clip)[0])
    if got >= 0:
        assert board.cell_of(board.centre_of(got)) == got


def test_off_board_and_clipped() -> None:
    board = Board.around(np.zeros(2), 5.0, 10)
    far = np.array([1e3, -1e3])
    assert board.cell_of(far) == -1
    assert board.cell_of(far, clip=True) == 9  # row 0, last column
    assert board.cell_of(np.array([1e300, 0.0]), clip=True) == \
        int(board.cell_of(np.array([[1e300, 0.0]]), clip=True)[0])
