//! Matrix products for the perceptrons' passes, with either operand
//! transposed without a copy.
//!
//! Why not `&a * b.transpose()`: `transpose()` copies the matrix, and for a
//! product with a dimension of 5 or less (the actor's 4-wide output layer,
//! the critic's 1-wide one, and their gradients) nalgebra loops over
//! matrix–vector products on strided slices it cannot vectorise — together a
//! fifth of a minibatch update (`perf`, session 24). Here large products go
//! to nalgebra's `gemm` (matrixmultiply) on strided views, and small ones to
//! a loop over contiguous columns that adds the same terms in the same
//! order as nalgebra's, so the results are the same bits as `&a * &b`
//! (tested).

use nalgebra::{DMatrix, DMatrixView, Dyn};

/// One operand of a product: a matrix, or its transpose.
#[derive(Debug, Clone, Copy)]
pub enum Operand<'a> {
    /// The matrix as it is.
    Plain(&'a DMatrix<f64>),
    /// Its transpose.
    Transposed(&'a DMatrix<f64>),
}

impl Operand<'_> {
    /// Rows and columns of the operand (after any transpose).
    fn shape(&self) -> (usize, usize) {
        match self {
            Self::Plain(m) => m.shape(),
            Self::Transposed(m) => (m.ncols(), m.nrows()),
        }
    }

    /// The operand as a view over the matrix's storage, strides swapped for
    /// a transpose.
    fn view(&self) -> DMatrixView<'_, f64, Dyn, Dyn> {
        match self {
            Self::Plain(m) => DMatrixView::from_slice_with_strides(
                m.as_slice(),
                m.nrows(),
                m.ncols(),
                1,
                m.nrows(),
            ),
            Self::Transposed(m) => DMatrixView::from_slice_with_strides(
                m.as_slice(),
                m.ncols(),
                m.nrows(),
                m.nrows(),
                1,
            ),
        }
    }

    /// Element (i, j) of the operand.
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        match self {
            Self::Plain(m) => m[(i, j)],
            Self::Transposed(m) => m[(j, i)],
        }
    }
}

/// Below or at this size in any dimension nalgebra's `gemm` does not call
/// matrixmultiply (nalgebra 0.35's `SMALL_DIM`).
const SMALL_DIM: usize = 5;

/// `a · b`. Panics when the inner dimensions differ (a programming error:
/// the layers' shapes are fixed when a network is built).
pub fn product(a: Operand<'_>, b: Operand<'_>) -> DMatrix<f64> {
    let ((m, k), (k2, n)) = (a.shape(), b.shape());
    assert_eq!(k, k2, "matrix product of {m}×{k} and {k2}×{n}");
    if m > SMALL_DIM && n > SMALL_DIM && k > SMALL_DIM {
        let mut out = DMatrix::zeros(m, n);
        out.gemm(1.0, &a.view(), &b.view(), 0.0);
        return out;
    }
    let mut out = DMatrix::zeros(m, n);
    if k == 0 || m == 0 {
        return out;
    }
    // nalgebra's order: each output column is a[:, 0]·b[0, j], then
    // a[:, l]·b[l, j] added for l = 1, 2, … in turn.
    let a_cols = match a {
        Operand::Plain(a) => std::borrow::Cow::Borrowed(a),
        Operand::Transposed(a) => std::borrow::Cow::Owned(a.transpose()),
    };
    let a_data = a_cols.as_slice();
    let columns = out.as_mut_slice().chunks_exact_mut(m).enumerate();
    // The narrow outputs (1 to 5 rows) sum in registers, a fixed number of
    // rows at a time; the rest over the column in memory.
    match m {
        1 => columns.for_each(|(j, c)| narrow::<1>(a_data, &b, j, c)),
        2 => columns.for_each(|(j, c)| narrow::<2>(a_data, &b, j, c)),
        3 => columns.for_each(|(j, c)| narrow::<3>(a_data, &b, j, c)),
        4 => columns.for_each(|(j, c)| narrow::<4>(a_data, &b, j, c)),
        5 => columns.for_each(|(j, c)| narrow::<5>(a_data, &b, j, c)),
        _ => columns.for_each(|(j, column)| {
            let first = b.at(0, j);
            for (o, &x) in column.iter_mut().zip(&a_data[..m]) {
                *o = x * first;
            }
            for l in 1..k {
                let coef = b.at(l, j);
                for (o, &x) in column.iter_mut().zip(&a_data[l * m..(l + 1) * m]) {
                    *o += x * coef;
                }
            }
        }),
    }
    out
}

/// Column `j` of `a · b` for an `a` of `M` rows (column-major `a_data`),
/// into `column`, summed in nalgebra's order.
#[inline]
fn narrow<const M: usize>(a_data: &[f64], b: &Operand<'_>, j: usize, column: &mut [f64]) {
    let first = b.at(0, j);
    let mut sum: [f64; M] = std::array::from_fn(|i| a_data[i] * first);
    for (l, a_col) in a_data.chunks_exact(M).enumerate().skip(1) {
        let coef = b.at(l, j);
        for (s, &x) in sum.iter_mut().zip(a_col) {
            *s += x * coef;
        }
    }
    column.copy_from_slice(&sum);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(r: usize, c: usize, salt: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |i, j| {
            (((i * 31 + j * 17 + salt * 7) % 23) as f64 - 11.0) / 7.3 + 1e-3 * (i as f64)
        })
    }

    fn same_bits(x: &DMatrix<f64>, y: &DMatrix<f64>) -> bool {
        x.shape() == y.shape()
            && x.iter()
                .zip(y.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }

    #[test]
    fn products_are_nalgebras_bit_for_bit_in_every_shape_the_networks_use() {
        // The shapes of the 19 → 64 → 64 → 4 actor and → 1 critic on a
        // minibatch of 64 and on a rollout step of 8, and some edges.
        let shapes = [
            (64, 19, 64),
            (64, 64, 64),
            (4, 64, 64),
            (1, 64, 64),
            (64, 4, 64),
            (64, 1, 64),
            (4, 64, 8),
            (1, 64, 8),
            (64, 19, 8),
            (3, 5, 2),
            (6, 6, 6),
            (6, 5, 7),
        ];
        for (salt, &(m, k, n)) in shapes.iter().enumerate() {
            let (a, b) = (matrix(m, k, salt), matrix(k, n, salt + 1));
            let expected = &a * &b;
            let (at, bt) = (a.transpose(), b.transpose());
            for (got, what) in [
                (product(Operand::Plain(&a), Operand::Plain(&b)), "a·b"),
                (
                    product(Operand::Transposed(&at), Operand::Plain(&b)),
                    "(aᵀ)ᵀ·b",
                ),
                (
                    product(Operand::Plain(&a), Operand::Transposed(&bt)),
                    "a·(bᵀ)ᵀ",
                ),
                (
                    product(Operand::Transposed(&at), Operand::Transposed(&bt)),
                    "(aᵀ)ᵀ·(bᵀ)ᵀ",
                ),
            ] {
                assert!(same_bits(&got, &expected), "{m}×{k}·{k}×{n}, {what}");
            }
        }
    }

    #[test]
    fn an_empty_inner_dimension_gives_zeros() {
        let (a, b) = (DMatrix::<f64>::zeros(3, 0), DMatrix::<f64>::zeros(0, 2));
        assert_eq!(
            product(Operand::Plain(&a), Operand::Plain(&b)),
            DMatrix::zeros(3, 2)
        );
    }
}
