//! The blocked cells of a raster as few axis-aligned rectangles.

/// A rectangle of cells: columns `col..col + width`, rows `row..row + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRect {
    pub col: usize,
    pub row: usize,
    pub width: usize,
    pub height: usize,
}

/// Rectangles of blocked cells that together cover every blocked cell of the `width x height`
/// raster `blocked` (row-major from the bottom row); they may overlap.
///
/// Greedy: in scan order, each blocked cell not yet covered seeds a rectangle grown to a maximal
/// one within the blocked cells, in two ways (right, up, left, down; and up, right, down, left),
/// of which the one covering more uncovered cells is kept. A wall of a raster plan, a band a
/// few cells thick, becomes one rectangle; a junction or a corner adds one or two.
pub fn cover_with_rectangles(width: usize, height: usize, blocked: &[bool]) -> Vec<CellRect> {
    assert_eq!(blocked.len(), width * height, "the raster has width x height cells");
    let mut covered = vec![false; blocked.len()];
    let mut out = Vec::new();
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            if !blocked[i] || covered[i] {
                continue;
            }
            let seed = CellRect { col, row, width: 1, height: 1 };
            let across = grow(seed, width, height, blocked, [Side::Right, Side::Up, Side::Left, Side::Down]);
            let along = grow(seed, width, height, blocked, [Side::Up, Side::Right, Side::Down, Side::Left]);
            let gain = |r: &CellRect| {
                (r.row..r.row + r.height)
                    .map(|rr| covered[rr * width + r.col..rr * width + r.col + r.width].iter().filter(|c| !**c).count())
                    .sum::<usize>()
            };
            let best = if gain(&along) > gain(&across) { along } else { across };
            for rr in best.row..best.row + best.height {
                covered[rr * width + best.col..rr * width + best.col + best.width].fill(true);
            }
            out.push(best);
        }
    }
    out
}

#[derive(Debug, Clone, Copy)]
enum Side {
    Right,
    Up,
    Left,
    Down,
}

/// Grows `r` on each side in turn for as long as the new column or row is all blocked.
fn grow(mut r: CellRect, width: usize, height: usize, blocked: &[bool], order: [Side; 4]) -> CellRect {
    let row_blocked = |row: usize, c0: usize, c1: usize| blocked[row * width + c0..row * width + c1].iter().all(|b| *b);
    let col_blocked = |col: usize, r0: usize, r1: usize| (r0..r1).all(|row| blocked[row * width + col]);
    for side in order {
        match side {
            Side::Right => {
                while r.col + r.width < width && col_blocked(r.col + r.width, r.row, r.row + r.height) {
                    r.width += 1;
                }
            }
            Side::Left => {
                while r.col > 0 && col_blocked(r.col - 1, r.row, r.row + r.height) {
                    r.col -= 1;
                    r.width += 1;
                }
            }
            Side::Up => {
                while r.row + r.height < height && row_blocked(r.row + r.height, r.col, r.col + r.width) {
                    r.height += 1;
                }
            }
            Side::Down => {
                while r.row > 0 && row_blocked(r.row - 1, r.col, r.col + r.width) {
                    r.row -= 1;
                    r.height += 1;
                }
            }
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn paint(width: usize, height: usize, rects: &[CellRect]) -> Vec<bool> {
        let mut out = vec![false; width * height];
        for r in rects {
            for row in r.row..r.row + r.height {
                out[row * width + r.col..row * width + r.col + r.width].fill(true);
            }
        }
        out
    }

    #[test]
    fn a_room_outline_is_four_rectangles() {
        let (w, h) = (12, 8);
        let blocked: Vec<bool> =
            (0..w * h).map(|i| (i % w) < 2 || (i % w) >= w - 2 || (i / w) == 0 || (i / w) == h - 1).collect();
        let rects = cover_with_rectangles(w, h, &blocked);
        assert_eq!(paint(w, h, &rects), blocked);
        assert_eq!(rects.len(), 4, "{rects:?}");
    }

    #[test]
    fn a_plus_shaped_junction_is_two_overlapping_rectangles() {
        let (w, h) = (9, 9);
        let blocked: Vec<bool> = (0..w * h).map(|i| (i % w) == 4 || (i / w) == 4).collect();
        let rects = cover_with_rectangles(w, h, &blocked);
        assert_eq!(paint(w, h, &rects), blocked);
        assert_eq!(rects.len(), 2, "{rects:?}");
    }

    proptest! {
        #[test]
        fn rectangles_cover_exactly_the_blocked_cells(
            (w, h, blocked) in (1usize..20, 1usize..20).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(proptest::bool::weighted(0.4), w * h))
            })
        ) {
            let rects = cover_with_rectangles(w, h, &blocked);
            prop_assert_eq!(paint(w, h, &rects), blocked.clone());
            // Every rectangle covers at least its seed, so there are never more than blocked cells.
            prop_assert!(rects.len() <= blocked.iter().filter(|b| **b).count());
        }
    }
}
