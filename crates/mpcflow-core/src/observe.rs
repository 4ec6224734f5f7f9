//! What a step can measure: totals over the fluid (momentum, kinetic temperature) and the Fourier
//! mode of the flow used for the Kolmogorov viscosity measurement. Sums run over fixed-size chunks
//! folded in order, so every figure is bit-for-bit independent of the thread count.

use crate::fluid::Particles;
use crate::par;

const CHUNK: usize = 1 << 14;

/// Σ f(i) over all particles, summed chunk by chunk in a fixed order.
fn ordered_sum<const K: usize>(n: usize, f: impl Fn(usize) -> [f64; K] + Sync + Send) -> [f64; K] {
    let jobs: Vec<usize> = (0..n.div_ceil(CHUNK)).collect();
    let partial = par::map(jobs, |k| {
        let mut s = [0.0; K];
        for i in k * CHUNK..((k + 1) * CHUNK).min(n) {
            let v = f(i);
            for j in 0..K {
                s[j] += v[j];
            }
        }
        s
    });
    let mut total = [0.0; K];
    for s in partial {
        for j in 0..K {
            total[j] += s[j];
        }
    }
    total
}

/// Total momentum Σ m v.
pub fn momentum(p: &Particles, m: f64) -> [f64; 3] {
    ordered_sum(p.len(), |i| [p.vx[i], p.vy[i], p.vz[i]]).map(|s| s * m)
}

/// Kinetic temperature m Σ |v − v̄|² / (3 (N − 1)) relative to the mean velocity v̄. Two passes
/// (mean first, then the deviations, with the residual of the mean removed), so that a common drift
/// far larger than the thermal speed costs no precision (a one-pass Σv² − N v̄² lost all of it
/// under a drift of 1e9 and went negative under g = 1e10).
pub fn kinetic_temperature(p: &Particles, m: f64) -> f64 {
    let n = p.len();
    if n < 2 {
        return 0.0;
    }
    let nf = n as f64;
    let [sx, sy, sz] = ordered_sum(n, |i| [p.vx[i], p.vy[i], p.vz[i]]);
    let mean = [sx / nf, sy / nf, sz / nf];
    let [dx, dy, dz, d2] = ordered_sum(n, |i| {
        let (x, y, z) = (p.vx[i] - mean[0], p.vy[i] - mean[1], p.vz[i] - mean[2]);
        [x, y, z, x * x + y * y + z * z]
    });
    let residual = (dx * dx + dy * dy + dz * dz) / nf;
    m * (d2 - residual).max(0.0) / (3.0 * (nf - 1.0))
}

/// The x-velocity's Fourier mode along y: (2/N) Σ v_x sin(k y) and (2/N) Σ v_x cos(k y). For a flow
/// u_x = A sin(k y) at uniform density the first is A.
pub fn shear_mode(p: &Particles, k: f64) -> [f64; 2] {
    let n = p.len();
    if n == 0 {
        return [0.0; 2];
    }
    let [s, c] = ordered_sum(n, |i| {
        let (sn, cs) = (k * p.y[i]).sin_cos();
        [p.vx[i] * sn, p.vx[i] * cs]
    });
    [2.0 * s / n as f64, 2.0 * c / n as f64]
}

/// Per radial bin of width R / bins (r = √(x² + y²)): [count, Σ v_z, Σ v_z², Σ (v_x² + v_y²)].
/// Particles at r = R (on the wall) fall in the last bin.
pub fn radial_profile(p: &Particles, radius: f64, bins: usize) -> Vec<[f64; 4]> {
    let n = p.len();
    let jobs: Vec<usize> = (0..n.div_ceil(CHUNK)).collect();
    let scale = bins as f64 / radius;
    let partial = par::map(jobs, |k| {
        let mut h = vec![[0.0; 4]; bins];
        for i in k * CHUNK..((k + 1) * CHUNK).min(n) {
            let r = (p.x[i] * p.x[i] + p.y[i] * p.y[i]).sqrt();
            let b = ((r * scale) as usize).min(bins - 1);
            let e = &mut h[b];
            e[0] += 1.0;
            e[1] += p.vz[i];
            e[2] += p.vz[i] * p.vz[i];
            e[3] += p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i];
        }
        h
    });
    let mut total = vec![[0.0; 4]; bins];
    for h in partial {
        for (t, e) in total.iter_mut().zip(h) {
            for j in 0..4 {
                t[j] += e[j];
            }
        }
    }
    total
}
