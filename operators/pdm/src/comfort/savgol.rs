//! scipy's Savitzky–Golay filter (`savgol_filter`, `mode='interp'`) as fixed linear maps of
//! one signal length: the interior weights, the edge fits and, for a window as long as the
//! signal, the rank-(p + 1) product they reduce to.

/// Solves a small dense system by Gaussian elimination with partial pivoting.
#[allow(clippy::needless_range_loop)] // index arithmetic reads as the textbook algorithm
fn solve_small(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            for k in col..n {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x
}

/// k (k − 1) ⋯ (k − deriv + 1): the factor differentiating u^k `deriv` times brings down.
fn falling(k: usize, deriv: usize) -> f64 {
    (0..deriv).map(|q| (k - q) as f64).product()
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

/// Filter weights for offsets `j − pos`, j = 0 … window−1 (scipy `savgol_coeffs` with
/// `use='dot'`): the minimum-norm solution of Σ_j h_j (j − pos)^k = k!/δ^k · [k = deriv].
fn savgol_weights(window: usize, polyorder: usize, deriv: usize, delta: f64) -> Vec<f64> {
    let pos = if window.is_multiple_of(2) { window as f64 / 2.0 - 0.5 } else { (window / 2) as f64 };
    let offsets: Vec<f64> = (0..window).map(|j| j as f64 - pos).collect();
    let m = polyorder + 1;
    // h = Vᵀ (V Vᵀ)⁻¹ e with V[k][j] = offset_j^k.
    let gram: Vec<Vec<f64>> =
        (0..m).map(|k| (0..m).map(|l| offsets.iter().map(|o| o.powi((k + l) as i32)).sum()).collect()).collect();
    let mut e = vec![0.0; m];
    if deriv < m {
        e[deriv] = factorial(deriv) / delta.powi(deriv as i32);
    }
    let z = solve_small(gram, e);
    offsets.iter().map(|o| (0..m).map(|k| z[k] * o.powi(k as i32)).sum()).collect()
}

/// The abscissae 0, 1, …, n−1 centred and scaled to about [−1, 1], and the Gram matrix of
/// the monomials up to `polyorder` on them.
struct CentredBasis {
    centre: f64,
    scale: f64,
    u: Vec<f64>,
    gram: Vec<Vec<f64>>,
}

impl CentredBasis {
    fn new(n: usize, polyorder: usize) -> Self {
        let centre = (n as f64 - 1.0) / 2.0;
        let scale = centre.max(1.0);
        let u: Vec<f64> = (0..n).map(|i| (i as f64 - centre) / scale).collect();
        let m = polyorder + 1;
        let gram: Vec<Vec<f64>> =
            (0..m).map(|k| (0..m).map(|l| u.iter().map(|x| x.powi((k + l) as i32)).sum()).collect()).collect();
        Self { centre, scale, u, gram }
    }
}

/// Least-squares polynomial through `values` at abscissae 0, 1, …; evaluates its `deriv`-th
/// derivative at the positions `at`, divided by δ^deriv (scipy's `_fit_edge`). Fitted on a
/// centred and scaled abscissa, which gives the same polynomial with better conditioning.
fn fit_edge(values: &[f64], polyorder: usize, deriv: usize, delta: f64, at: std::ops::Range<usize>) -> Vec<f64> {
    let CentredBasis { centre, scale, u, gram } = CentredBasis::new(values.len(), polyorder);
    let m = polyorder + 1;
    let rhs: Vec<f64> = (0..m).map(|k| u.iter().zip(values).map(|(x, v)| x.powi(k as i32) * v).sum()).collect();
    let c = solve_small(gram, rhs);
    at.map(|i| {
        let x = (i as f64 - centre) / scale;
        // d^deriv/di^deriv of Σ c_k ((i − centre)/scale)^k.
        let mut value = 0.0;
        for (k, ck) in c.iter().enumerate().skip(deriv) {
            value += ck * falling(k, deriv) * x.powi((k - deriv) as i32) / scale.powi(deriv as i32);
        }
        value / delta.powi(deriv as i32)
    })
    .collect()
}

/// Polynomial orders a plan supports, plus one (the comfort filters use up to 3).
const MAX_LOW_RANK: usize = 4;

/// scipy's `savgol_filter` for one signal length and one set of parameters, precomputed: the
/// filter is linear, so the interior weights and the edge fits become fixed matrices.
///
/// Every matrix is stored by input sample (column-major), so that [`SavgolPlan::apply`] adds
/// one sample's contribution to all the outputs it reaches at once: the loops run across
/// outputs, which the compiler vectorises, while each output still sums its terms in sample
/// order, as a row-by-row dot product does, so the results are the same to the bit.
#[derive(Debug, Clone)]
pub struct SavgolPlan {
    n: usize,
    window: usize,
    start: usize,
    weights: Vec<f64>,
    /// Outputs 0 … half−1 from samples 0 … window−1: `head[j * half + r]` weighs sample j
    /// in output r.
    head: Vec<f64>,
    /// Outputs n−half … n−1 from the last `window` samples, laid out as `head`.
    tail: Vec<f64>,
    half: usize,
    /// For window = n: outputs = basis · (projection · x).
    pub(super) low_rank: Option<LowRank>,
}

/// A full-window filter as a rank-(p+1) product.
#[derive(Debug, Clone)]
pub(super) struct LowRank {
    /// p + 1.
    pub(super) rank: usize,
    /// `projection[i][k]` weighs sample i in coefficient k (zero for k ≥ rank).
    pub(super) projection: Vec<[f64; MAX_LOW_RANK]>,
    /// `basis[k * n + i]` weighs coefficient k in output i.
    basis: Vec<f64>,
    /// The same outputs as one polynomial of the centred abscissa: output i is Σ_k c_k ·
    /// factor_k · u_i^(k − deriv) over k ≥ deriv ([`certificate::PolynomialBound`] reads it).
    pub(super) deriv: usize,
    pub(super) factor: [f64; MAX_LOW_RANK],
    pub(super) u: Vec<f64>,
}

impl SavgolPlan {
    pub fn new(n: usize, window: usize, polyorder: usize, deriv: usize, delta: f64) -> Self {
        let window = window.min(n);
        let weights = savgol_weights(window, polyorder, deriv, delta);
        // convolve1d with an even kernel shifts it by one sample: the first sample used for
        // output i is i − (window/2 − 1); for an odd kernel, i − window/2.
        let start = if window.is_multiple_of(2) { window / 2 - 1 } else { window / 2 };
        let half = window / 2;
        // The edge fits are linear in the samples: fit each unit vector, whose outputs are
        // that sample's column.
        let edge = |at: std::ops::Range<usize>| -> Vec<f64> {
            (0..window)
                .flat_map(|j| {
                    let unit: Vec<f64> = (0..window).map(|i| if i == j { 1.0 } else { 0.0 }).collect();
                    fit_edge(&unit, polyorder, deriv, delta, at.clone())
                })
                .collect()
        };
        assert!(
            polyorder < MAX_LOW_RANK,
            "polyorder {polyorder}: the comfort filters use at most {}",
            MAX_LOW_RANK - 1
        );
        let low_rank = (window == n).then(|| {
            // Fit on the centred, scaled abscissa u_i; derivative factors fold into the basis.
            let CentredBasis { scale, u, gram, .. } = CentredBasis::new(n, polyorder);
            let rank = polyorder + 1;
            // projection = (VᵀV)⁻¹ Vᵀ, column by column.
            let projection: Vec<[f64; MAX_LOW_RANK]> = (0..n)
                .map(|i| {
                    let column = solve_small(gram.clone(), (0..rank).map(|k| u[i].powi(k as i32)).collect());
                    std::array::from_fn(|k| if k < rank { column[k] } else { 0.0 })
                })
                .collect();
            let basis: Vec<f64> = (0..rank)
                .flat_map(|k| {
                    let u = &u;
                    (0..n).map(move |i| {
                        if k < deriv {
                            return 0.0;
                        }
                        falling(k, deriv) * u[i].powi((k - deriv) as i32)
                            / scale.powi(deriv as i32)
                            / delta.powi(deriv as i32)
                    })
                })
                .collect();
            let factor = std::array::from_fn(|k| {
                if k < deriv || k >= rank {
                    0.0
                } else {
                    falling(k, deriv) / scale.powi(deriv as i32) / delta.powi(deriv as i32)
                }
            });
            LowRank { rank, projection, basis, deriv, factor, u }
        });
        Self { n, window, start, weights, head: edge(0..half), tail: edge(window - half..window), half, low_rank }
    }

    /// A bound on |output| / max |input| of [`Self::apply`] as computed, rounding included:
    /// the largest absolute row sum of its weights (for a full window, of the product of the
    /// projection's and the basis' absolute values, which the two stages of rounding follow).
    pub(crate) fn abs_gain(&self) -> f64 {
        let n = self.n;
        if let Some(LowRank { rank, projection, basis, .. }) = &self.low_rank {
            let per_coefficient: Vec<f64> =
                (0..*rank).map(|k| projection.iter().map(|weights| weights[k].abs()).sum()).collect();
            return (0..n)
                .map(|i| (0..*rank).map(|k| basis[k * n + i].abs() * per_coefficient[k]).sum::<f64>())
                .fold(0.0, f64::max);
        }
        let interior: f64 = self.weights.iter().map(|w| w.abs()).sum();
        let edge_columns = self.half.max(1);
        let edge = |matrix: &[f64]| -> f64 {
            (0..edge_columns)
                .map(|r| matrix.chunks_exact(edge_columns).map(|column| column[r].abs()).sum::<f64>())
                .fold(0.0, f64::max)
        };
        interior.max(edge(&self.head)).max(edge(&self.tail))
    }

    /// Filters `x` (of the plan's length) into `y`.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.n);
        let n = self.n;
        let y = &mut y[..n];
        if let Some(LowRank { rank, projection, basis, .. }) = &self.low_rank {
            // window = n: every output is the one least-squares polynomial through all samples.
            // (Fixed arrays, not Vecs: this runs several times per scored proposal.)
            // −0.0, the neutral element `Iterator::sum` starts from.
            let mut coefficients = [-0.0; MAX_LOW_RANK];
            for (weights, v) in projection.iter().zip(x) {
                for (c, w) in coefficients.iter_mut().zip(weights) {
                    *c += w * v;
                }
            }
            sum_of_scaled_columns(y, basis.chunks_exact(n).zip(coefficients).take(*rank));
            return;
        }
        let (window, half) = (self.window, self.half);
        // Interior: output i sums weights[j] · x[i − start + j] over j.
        let interior = &mut y[half..n - half];
        let (first, len) = (half - self.start, interior.len());
        sum_of_scaled_columns(
            interior,
            self.weights.iter().enumerate().map(|(j, w)| (&x[first + j..first + j + len], *w)),
        );
        let (head, rest) = y.split_at_mut(half);
        let edge_columns = half.max(1);
        sum_of_scaled_columns(head, self.head.chunks_exact(edge_columns).zip(x[..window].iter().copied()));
        let tail_samples = x[n - window..].iter().copied();
        sum_of_scaled_columns(&mut rest[n - 2 * half..], self.tail.chunks_exact(edge_columns).zip(tail_samples));
    }
}

/// `outputs[r] = Σ_j scale_j · column_j[r]`, the terms added in j order, as a dot product of
/// row r sums them (so the same bits), but one column at a time across all outputs, a loop the
/// compiler vectorises.
#[inline]
fn sum_of_scaled_columns<'a>(outputs: &mut [f64], terms: impl IntoIterator<Item = (&'a [f64], f64)>) {
    let mut terms = terms.into_iter();
    let Some((column, scale)) = terms.next() else { return };
    for (out, w) in outputs.iter_mut().zip(column) {
        *out = w * scale;
    }
    for (column, scale) in terms {
        for (out, w) in outputs.iter_mut().zip(column) {
            *out += w * scale;
        }
    }
}

/// scipy's `savgol_filter(x, window, polyorder, deriv, delta, mode='interp')`.
pub fn savgol_filter(x: &[f64], window: usize, polyorder: usize, deriv: usize, delta: f64) -> Vec<f64> {
    let plan = SavgolPlan::new(x.len(), window, polyorder, deriv, delta);
    let mut y = vec![0.0; x.len()];
    plan.apply(x, &mut y);
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn savgol_reproduces_polynomials() {
        // A quadratic is reproduced exactly by an odd window with polyorder 2, edges included.
        let q = |t: f64| 0.5 * t * t - 3.0 * t + 2.0;
        let x: Vec<f64> = (0..41).map(|i| q(i as f64)).collect();
        for window in [5, 41] {
            let y = savgol_filter(&x, window, 2, 0, 1.0);
            for (a, b) in x.iter().zip(&y) {
                assert!((a - b).abs() < 1e-9, "window {window}: {a} vs {b}");
            }
        }
        // scipy centres an even kernel half a sample late: the interior holds the fit at i + ½,
        // the edges (from the polynomial fits) the fit at i.
        let y = savgol_filter(&x, 8, 2, 0, 1.0);
        for (i, v) in y.iter().enumerate() {
            let expected = if (4..37).contains(&i) { q(i as f64 + 0.5) } else { q(i as f64) };
            assert!((v - expected).abs() < 1e-9, "{i}: {v} vs {expected}");
        }
        let d = savgol_filter(&x, 5, 2, 1, 0.1);
        for (i, v) in d.iter().enumerate() {
            assert!((v - (i as f64 - 3.0) / 0.1).abs() < 1e-8, "{i}: {v}");
        }
    }
}
