//! Grids packed for a replay buffer: a far grid `[2, S, S]` of four-state cells as `S² / 8`
//! floats ([`Feature::FarGrid`](crate::agent::features::Feature::FarGrid), Fig. 4's concurrent
//! setup, whose learner keeps the grids themselves), exact both ways.

/// Grid cells one float of [`Feature::FarGrid`] holds: a cell has four states (free,
/// unknown, occupied, the target's), two bits, and 16 bits are exact in an `f32`.
pub const CELLS_PER_FLOAT: usize = 8;

/// Appends grid `[2, side, side]` (occupancy 0 / 0.5 / 1, target 0 / 1) packed: cell `c`'s
/// state (0 free, 1 unknown, 2 occupied, 3 the target's) is digit `c mod 8` in base 4 of float
/// `c / 8`. Exact: grids hold no other values ([`crate::sim::sensor::cell_state`]).
pub fn pack_grid(grid: &[f32], side: usize, out: &mut Vec<f32>) {
    let cells = side * side;
    assert_eq!(grid.len(), 2 * cells, "a grid is [2, {side}, {side}]");
    let (occupancy, target) = grid.split_at(cells);
    for k in (0..cells).step_by(CELLS_PER_FLOAT) {
        let packed = (k..k + CELLS_PER_FLOAT).rev().fold(0u32, |v, c| {
            let state = ((occupancy[c] * 2.0).round() as u32 + (target[c] > 0.5) as u32).min(3);
            v * 4 + state
        });
        out.push(packed as f32);
    }
}

/// Packed grids `[B, side² / 8]` ([`pack_grid`]) → grids `[B, 2, side, side]`, on their device.
pub fn unpack_grids(packed: burn::Tensor<2>, side: usize) -> burn::Tensor<4> {
    let b = packed.dims()[0];
    // Digit k of v: floor(v / 4^k) − 4·floor(v / 4^(k+1)); exact, as the divisors are powers of 2.
    let shifted = |k: i32| packed.clone().div_scalar(4f32.powi(k)).floor();
    let digits: Vec<burn::Tensor<2>> = (0..CELLS_PER_FLOAT as i32).map(|k| shifted(k) - shifted(k + 1).mul_scalar(4.0)).collect();
    let state = burn::Tensor::stack::<3>(digits, 2).reshape([b, side * side]);
    let occupancy = state.clone().clamp_max(2.0).div_scalar(2.0);
    let target = state.sub_scalar(2.0).clamp(0.0, 1.0);
    burn::Tensor::stack::<3>(vec![occupancy, target], 1).reshape([b, 2, side, side])
}
