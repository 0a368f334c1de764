//! Simplex interpolation on a grid: the Kuhn (Freudenthal) triangulation of every hyper cube
//! into n! simplices (Davies, NIPS 1996; Munos and Moore, 2002). A query touches the n + 1
//! vertices of the simplex holding it instead of the 2^n of its cube, in O(n log n).
//!
//! With f the local coordinates of x in its cell (each in [0, 1], footnote 1's unit length)
//! and the axes sorted by f descending (p1, ..., pn), the simplex's vertices are v0 = the
//! cell's lower corner and v_k = v_(k-1) + e_(pk), with barycentric weights 1 - f_p1,
//! f_p1 - f_p2, ..., f_p(n-1) - f_pn, f_pn. They are non-negative and sum to one (eq. 4
//! holds), are exact at vertices and reproduce x (linear precision); on a face shared by two
//! simplices (f_pk = f_p(k+1)) the weight of the vertex where they differ is 0, so the
//! interpolation is continuous. Equal f are ordered by axis, which only picks one of the
//! simplices sharing that face.

/// The most axes a grid may have: its 2^n corners must stay few enough to enumerate, and the
/// simplex's order of the axes is kept on the stack.
pub const MAX_AXES: usize = 16;

/// The n + 1 contribution values of the simplex holding a point, from its cell on each axis:
/// `lower[k]` (the cell's lower vertex on axis k), `f[k]` (local coordinate) and the grid's
/// `strides`. `idx` and `w` take n + 1 values, v0 first.
#[inline]
pub fn weights_into(
    lower: &[usize],
    f: &[f64],
    strides: &[usize],
    idx: &mut [usize],
    w: &mut [f64],
) {
    let n = f.len();
    // f descending, ties by axis, so the simplex is deterministic. Each axis's place is the
    // number of axes before it in that order (the axes before it with f >= f_a, those after
    // it with f > f_a): n^2 comparisons without a branch, cheaper than a sort whose branches
    // follow the data (n is at most 16; measured in examples/simplex_cost.rs).
    let mut order = [0usize; MAX_AXES];
    let order = &mut order[..n];
    for (a, &fa) in f.iter().enumerate() {
        let before = f[..a].iter().filter(|&&fb| fb >= fa).count();
        let after = f[a + 1..].iter().filter(|&&fb| fb > fa).count();
        order[before + after] = a;
    }
    let mut v: usize = lower.iter().zip(strides).map(|(l, s)| l * s).sum();
    let mut above = 1.0; // f of the previous axis in the order (1 for v0)
    for (k, &p) in order.iter().enumerate() {
        idx[k] = v;
        w[k] = above - f[p];
        above = f[p];
        v += strides[p];
    }
    idx[n] = v;
    w[n] = above;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_dimensional_cell_splits_along_the_diagonal() {
        // f = (0.25, 0.75): axis 1 first, so v0 = 0, v1 = 0 + e_1 (stride 1), v2 = v1 + e_0.
        let (mut idx, mut w) = ([0; 3], [0.0; 3]);
        weights_into(&[0, 0], &[0.25, 0.75], &[2, 1], &mut idx, &mut w);
        assert_eq!(idx, [0, 1, 3]);
        assert_eq!(w, [0.25, 0.5, 0.25]);
    }
}
