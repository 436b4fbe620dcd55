//! The measurement update every aid source shares: innovation statistics, the Joseph-form
//! update, the chi-square gate and its quantiles.

use nalgebra::SMatrix;

use super::state::*;
use crate::frames::wrap_pi;

/// `M Hᵀ` visiting only the non-zero columns of `H`: a vision Jacobian touches 10 of the 19
/// states, GPS and compass fewer, and the columns of `M` are contiguous.
fn times_ht<const M: usize, const N: usize>(
    m: &StateCov<N>,
    h: &SMatrix<f64, M, N>,
) -> SMatrix<f64, N, M> {
    let mut out = SMatrix::<f64, N, M>::zeros();
    for k in 0..N {
        let mk = m.column(k);
        for i in 0..M {
            let hik = h[(i, k)];
            if hik.abs() > 0.0 {
                out.column_mut(i).axpy(hik, &mk, 1.0);
            }
        }
    }
    out
}

/// Innovation covariance `S = H P Hᵀ + R` and the normalised innovation squared `yᵀ S⁻¹ y`.
pub fn innovation_stats<const M: usize, const N: usize>(
    s: &FilterState<N>,
    inn: &Innovation<M, N>,
    source: &'static str,
) -> Result<(SMatrix<f64, M, M>, f64), FusionError> {
    let pht = times_ht(&s.p, &inn.h);
    let (sm, nis) = stats_from(inn, &pht, source)?;
    Ok((sm, nis))
}

fn stats_from<const M: usize, const N: usize>(
    inn: &Innovation<M, N>,
    pht: &SMatrix<f64, N, M>,
    source: &'static str,
) -> Result<(SMatrix<f64, M, M>, f64), FusionError> {
    let sm = inn.h * pht + inn.r;
    let chol = sm.cholesky().ok_or(FusionError::Singular(source))?;
    let nis = inn.y.dot(&chol.solve(&inn.y));
    if !nis.is_finite() {
        return Err(FusionError::Singular(source));
    }
    Ok((sm, nis))
}

/// The Joseph-form update `P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ`, `x ← x + K y`.
///
/// `I − K H` is never formed: `(I − K H) P = P − K (H P)` and
/// `A (I − K H)ᵀ + K R Kᵀ = A + (K R − A Hᵀ) Kᵀ`, so the cost is two `19 × M × 19` products and
/// two sparse `· Hᵀ`. The result is symmetrised.
pub fn joseph_update<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    sm: &SMatrix<f64, M, M>,
    source: &'static str,
) -> Result<(), FusionError> {
    let pht = times_ht(&s.p, &inn.h);
    joseph_with(s, inn, &pht, sm, source)
}

fn joseph_with<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    pht: &SMatrix<f64, N, M>,
    sm: &SMatrix<f64, M, M>,
    source: &'static str,
) -> Result<(), FusionError> {
    let chol = sm.cholesky().ok_or(FusionError::Singular(source))?;
    // K = P Hᵀ S⁻¹, so Kᵀ = S⁻¹ (P Hᵀ)ᵀ (S symmetric).
    let kt: SMatrix<f64, M, N> = chol.solve(&pht.transpose());
    let k = kt.transpose();
    if !k.iter().all(|v| v.is_finite()) {
        return Err(FusionError::Singular(source));
    }
    let a: StateCov<N> = s.p - k * pht.transpose();
    let aht = times_ht(&a, &inn.h);
    s.p = a + (k * inn.r - aht) * kt;
    symmetrise(&mut s.p);
    s.x += k * inn.y;
    s.x[idx::YAW] = wrap_pi(s.x[idx::YAW]);
    s.x[idx::PLAT_YAW] = wrap_pi(s.x[idx::PLAT_YAW]);
    debug_assert!(covariance_ok(&s.p), "covariance lost symmetry or positivity");
    Ok(())
}

pub(crate) fn symmetrise<const N: usize>(p: &mut StateCov<N>) {
    for c in 0..N {
        for r in (c + 1)..N {
            let m = 0.5 * (p[(r, c)] + p[(c, r)]);
            p[(r, c)] = m;
            p[(c, r)] = m;
        }
    }
}

/// Symmetric with a positive, finite diagonal (the cheap necessary conditions of positive
/// definiteness, checked in debug builds and by tests).
pub fn covariance_ok<const N: usize>(p: &StateCov<N>) -> bool {
    (0..N).all(|i| p[(i, i)].is_finite() && p[(i, i)] > 0.0)
        && (0..N).all(|c| {
            (0..c).all(|r| (p[(r, c)] - p[(c, r)]).abs() <= 1e-9 * (1.0 + p[(r, c)].abs()))
        })
}

/// Runs the gate and the update: the shared tail of every source's fusion.
pub fn gated_update<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    gate: f64,
    source: &'static str,
) -> Result<f64, FusionError> {
    if !(inn.y.iter().all(|v| v.is_finite()) && inn.h.iter().all(|v| v.is_finite())) {
        return Err(FusionError::NotFinite(source));
    }
    let pht = times_ht(&s.p, &inn.h);
    let (sm, nis) = stats_from(inn, &pht, source)?;
    if nis > gate {
        return Err(FusionError::Gate { source_name: source, nis, threshold: gate });
    }
    joseph_with(s, inn, &pht, &sm, source)?;
    Ok(nis)
}

/// The gated update, and, when the gate refuses it and `manoeuvre` is on, the same update tried
/// once more on a copy of the state whose covariance `open` widened (an unmodelled manoeuvre);
/// the copy is kept only if it passes the same gate, otherwise the first verdict stands. `y` and
/// `H` depend on the mean alone, which `open` leaves as it is: one innovation serves both tries.
pub fn gated_update_or_manoeuvre<const M: usize, const N: usize>(
    s: &mut FilterState<N>,
    inn: &Innovation<M, N>,
    gate: f64,
    source: &'static str,
    manoeuvre: bool,
    open: impl FnOnce(&mut StateCov<N>),
) -> Result<f64, FusionError> {
    let first = gated_update(s, inn, gate, source);
    if !manoeuvre || !matches!(first, Err(FusionError::Gate { .. })) {
        return first;
    }
    let mut trial = s.clone();
    open(&mut trial.p);
    match gated_update(&mut trial, inn, gate, source) {
        Ok(nis) => {
            *s = trial;
            Ok(nis)
        }
        Err(_) => first,
    }
}

/// The chi-square quantile: the `p` point of the distribution with `k` degrees of freedom.
pub fn chi2_quantile(k: usize, p: f64) -> f64 {
    let kf = k as f64;
    let (mut lo, mut hi) = (0.0, kf + 40.0 * (2.0 * kf).sqrt() + 100.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_cdf(k, mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The chi-square distribution function: the regularised lower gamma `P(k/2, x/2)` by its
/// series, which converges for every `x` and is fast for the small `k` of measurements.
pub fn chi2_cdf(k: usize, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let a = k as f64 / 2.0;
    let z = x / 2.0;
    // ln Γ(a + 1) for half-integer a, by recursion from Γ(1) = 1 or Γ(3/2) = √π / 2.
    let mut ln_gamma =
        if k.is_multiple_of(2) { 0.0 } else { (std::f64::consts::PI.sqrt() / 2.0).ln() };
    let mut b = if k.is_multiple_of(2) { 1.0 } else { 1.5 };
    while b < a + 1.0 - 1e-9 {
        ln_gamma += b.ln();
        b += 1.0;
    }
    let mut term = 1.0;
    let mut sum = 1.0;
    for n in 1..5000 {
        term *= z / (a + n as f64);
        sum += term;
        if term < 1e-17 * sum {
            break;
        }
    }
    (a * z.ln() - z - ln_gamma + sum.ln()).exp().min(1.0)
}
