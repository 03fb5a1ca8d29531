//! The paper's printed numbers (docs/model.md §4.4): checks to report against, never inputs.

/// The printed `P12` for the case 1 weights, rows/cols `x, y, z, ψ, θ, φ`.
pub const PRINTED_P12: [[f64; 6]; 6] = [
    [53.0, 0.0, 0.0, 0.0, -447.0, 0.0],
    [0.0, 45.0, 0.0, 0.0, 0.0, 316.0],
    [0.0, 0.0, 1581.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 316.0, 0.0, 0.0],
    [2783.0, 0.0, 0.0, 0.0, 46755.0, 0.0],
    [0.0, 1734.0, 0.0, 0.0, 0.0, 27970.0],
];

/// The printed `P22` for the case 1 weights.
pub const PRINTED_P22: [[f64; 6]; 6] = [
    [182.0, 0.0, 0.0, 0.0, -2113.0, 0.0],
    [0.0, 143.0, 0.0, 0.0, 0.0, 1380.0],
    [0.0, 0.0, 5628.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 3571.0, 0.0, 0.0],
    [-2113.0, 0.0, 0.0, 0.0, 61160.0, 0.0],
    [0.0, 1380.0, 0.0, 0.0, 0.0, 33450.0],
];

/// Coordinate names of the P blocks' rows and columns.
pub const COORDS: [&str; 6] = ["x", "y", "z", "psi", "theta", "phi"];

/// One entry of the comparison of a computed P block with the printed one.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Comparison {
    /// Block name, `P12` or `P22`.
    pub block: &'static str,
    /// Row coordinate.
    pub row: &'static str,
    /// Column coordinate.
    pub col: &'static str,
    /// Computed value.
    pub computed: f64,
    /// Printed value.
    pub printed: f64,
    /// `computed − printed`.
    pub difference: f64,
    /// Whether the computed value rounds to the printed integer (`|difference| ≤ 0.5`).
    pub agrees: bool,
}

/// Compares `P12 = P[0:6, 6:12]` and `P22 = P[6:12, 6:12]` of a 12x12 `P` with the printed blocks.
pub fn compare_p(p: &nalgebra::SMatrix<f64, 12, 12>) -> Vec<Comparison> {
    let mut out = Vec::with_capacity(72);
    for (block, printed, r0) in [("P12", &PRINTED_P12, 0usize), ("P22", &PRINTED_P22, 6usize)] {
        for i in 0..6 {
            for j in 0..6 {
                let computed = p[(r0 + i, 6 + j)];
                let difference = computed - printed[i][j];
                out.push(Comparison {
                    block,
                    row: COORDS[i],
                    col: COORDS[j],
                    computed,
                    printed: printed[i][j],
                    difference,
                    agrees: difference.abs() <= 0.5,
                });
            }
        }
    }
    out
}
