//! Exact Gaussian elimination over `Rational64`.
//!
//! The dimension matrix is tiny (4 rows, a few dozen columns, small integer or half-integer
//! entries), so exact arithmetic costs nothing and spares us tolerances: a rank or a null
//! space computed here is the true one, and Pi-group exponents come out as the paper's
//! integers rather than `0.9999999`.

use num_rational::Rational64;

use super::dimension::{ONE, ZERO};

/// A dense row-major matrix of rationals.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RatMatrix {
    rows: usize,
    cols: usize,
    data: Vec<Rational64>,
}

/// Reduced row echelon form of a matrix and the columns holding its pivots.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rref {
    /// The reduced matrix: each pivot is 1 and the only non-zero entry of its column.
    pub matrix: RatMatrix,
    /// Pivot column of each non-zero row, increasing; its length is the rank.
    pub pivots: Vec<usize>,
}

impl RatMatrix {
    /// The `rows × cols` zero matrix.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        RatMatrix {
            rows,
            cols,
            data: vec![ZERO; rows * cols],
        }
    }

    /// Builds a matrix from its columns, each of length `rows`.
    ///
    /// The dimension matrix is naturally a list of columns (one per variable).
    pub fn from_columns(rows: usize, columns: &[Vec<Rational64>]) -> Self {
        let mut m = RatMatrix::zeros(rows, columns.len());
        for (j, c) in columns.iter().enumerate() {
            assert_eq!(
                c.len(),
                rows,
                "column {j} has {} entries, expected {rows}",
                c.len()
            );
            for (i, v) in c.iter().enumerate() {
                m[(i, j)] = *v;
            }
        }
        m
    }

    /// Builds a matrix from integer rows (handy in tests).
    pub fn from_int_rows(rows: &[&[i64]]) -> Self {
        let cols = rows.first().map_or(0, |r| r.len());
        let mut m = RatMatrix::zeros(rows.len(), cols);
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(
                r.len(),
                cols,
                "row {i} has {} entries, expected {cols}",
                r.len()
            );
            for (j, v) in r.iter().enumerate() {
                m[(i, j)] = Rational64::from_integer(*v);
            }
        }
        m
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Column `j` as a vector.
    pub fn column(&self, j: usize) -> Vec<Rational64> {
        (0..self.rows).map(|i| self[(i, j)]).collect()
    }

    /// Gauss–Jordan elimination, scanning columns left to right.
    ///
    /// Scanning left to right means the pivots are the *first* maximal independent set of
    /// columns; the Pi analysis relies on this by placing the chosen basic variables first.
    pub fn rref(&self) -> Rref {
        let mut a = self.clone();
        let mut pivots = Vec::new();
        let mut row = 0;
        for col in 0..a.cols {
            if row == a.rows {
                break;
            }
            let Some(p) = (row..a.rows).find(|&i| a[(i, col)] != ZERO) else {
                continue;
            };
            a.swap_rows(row, p);
            let inv = ONE / a[(row, col)];
            for j in col..a.cols {
                a[(row, j)] *= inv;
            }
            for i in 0..a.rows {
                let f = a[(i, col)];
                if i != row && f != ZERO {
                    for j in col..a.cols {
                        let v = a[(row, j)];
                        a[(i, j)] -= f * v;
                    }
                }
            }
            pivots.push(col);
            row += 1;
        }
        Rref { matrix: a, pivots }
    }

    /// Rank: the number of linearly independent columns.
    pub fn rank(&self) -> usize {
        self.rref().pivots.len()
    }

    /// A basis of the null space `{ n : A n = 0 }`, one vector per non-pivot column.
    ///
    /// Vector `k` has a 1 at the k-th free column, 0 at the other free columns and
    /// `-R[i, free]` at pivot column `i`: exactly the exponent vector of a Pi group,
    /// eq. (8), when the pivots are the basic variables.
    pub fn null_space(&self) -> Vec<Vec<Rational64>> {
        let Rref { matrix: r, pivots } = self.rref();
        (0..self.cols)
            .filter(|j| !pivots.contains(j))
            .map(|free| {
                let mut n = vec![ZERO; self.cols];
                n[free] = ONE;
                for (i, &p) in pivots.iter().enumerate() {
                    n[p] = -r[(i, free)];
                }
                n
            })
            .collect()
    }

    /// Solves the square system `A x = b`; `None` when `A` is singular or not square.
    pub fn solve(&self, b: &[Rational64]) -> Option<Vec<Rational64>> {
        if self.rows != self.cols || b.len() != self.rows {
            return None;
        }
        let mut aug = RatMatrix::zeros(self.rows, self.cols + 1);
        for i in 0..self.rows {
            for j in 0..self.cols {
                aug[(i, j)] = self[(i, j)];
            }
            aug[(i, self.cols)] = b[i];
        }
        let Rref { matrix, pivots } = aug.rref();
        if pivots.len() != self.rows || pivots.iter().any(|&p| p >= self.cols) {
            return None;
        }
        Some((0..self.rows).map(|i| matrix[(i, self.cols)]).collect())
    }

    /// The product `A x`.
    pub fn mul_vec(&self, x: &[Rational64]) -> Vec<Rational64> {
        assert_eq!(
            x.len(),
            self.cols,
            "vector length must equal the column count"
        );
        (0..self.rows)
            .map(|i| (0..self.cols).fold(ZERO, |acc, j| acc + self[(i, j)] * x[j]))
            .collect()
    }

    fn swap_rows(&mut self, a: usize, b: usize) {
        if a != b {
            for j in 0..self.cols {
                self.data.swap(a * self.cols + j, b * self.cols + j);
            }
        }
    }
}

impl core::ops::Index<(usize, usize)> for RatMatrix {
    type Output = Rational64;
    fn index(&self, (i, j): (usize, usize)) -> &Rational64 {
        assert!(
            i < self.rows && j < self.cols,
            "index ({i}, {j}) out of bounds"
        );
        &self.data[i * self.cols + j]
    }
}

impl core::ops::IndexMut<(usize, usize)> for RatMatrix {
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut Rational64 {
        assert!(
            i < self.rows && j < self.cols,
            "index ({i}, {j}) out of bounds"
        );
        &mut self.data[i * self.cols + j]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(n: i64, d: i64) -> Rational64 {
        Rational64::new(n, d)
    }

    #[test]
    fn rref_of_a_rank_two_matrix() {
        let a = RatMatrix::from_int_rows(&[&[1, 2, 3], &[2, 4, 6], &[1, 0, 1]]);
        let Rref { matrix, pivots } = a.rref();
        assert_eq!(pivots, vec![0, 1]);
        assert_eq!(matrix.column(2), vec![r(1, 1), r(1, 1), r(0, 1)]);
        assert_eq!(a.rank(), 2);
    }

    #[test]
    fn null_space_vectors_are_annihilated() {
        let a = RatMatrix::from_int_rows(&[&[1, 2, 3, 4], &[0, 1, 1, 2]]);
        let ns = a.null_space();
        assert_eq!(ns.len(), 2);
        for n in &ns {
            assert!(a.mul_vec(n).iter().all(|v| *v == ZERO));
        }
        // Free column 2: pivot entries are minus the reduced column (1, 1).
        assert_eq!(ns[0], vec![r(-1, 1), r(-1, 1), r(1, 1), r(0, 1)]);
    }

    #[test]
    fn solve_with_fractions() {
        let a = RatMatrix::from_int_rows(&[&[2, 0], &[0, 4]]);
        assert_eq!(a.solve(&[r(1, 1), r(1, 1)]), Some(vec![r(1, 2), r(1, 4)]));
        let singular = RatMatrix::from_int_rows(&[&[1, 2], &[2, 4]]);
        assert_eq!(singular.solve(&[r(1, 1), r(0, 1)]), None);
    }

    #[test]
    fn zero_and_empty_matrices() {
        assert_eq!(RatMatrix::zeros(3, 2).rank(), 0);
        assert_eq!(RatMatrix::zeros(3, 2).null_space().len(), 2);
        assert_eq!(RatMatrix::zeros(4, 0).rank(), 0);
    }
}
