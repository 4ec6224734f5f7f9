//! What f32 particle storage could save at most: the memory-bound passes of an MPCD step modelled
//! on mpcflow's (flight with the cell index and the per-chunk histogram; the counting sort, with the
//! arrays permuted into cell order every fourth step; the collision's reads and writes of every
//! particle through the sort's order, with a cell's sums in f64), run on the same 2.5·10⁶
//! particles in f64 and in f32 arrays, in blocks of 4 steps alternating, and timed per pass.
//! Not the engine: its collision arithmetic (draws, Θ⁻¹) is left out, so the difference of the
//! two columns bounds what halving the bytes would gain (docs/performance.md, session 19).
//!
//! The loops are left to the compiler's vectorizer, so build for the processor, in a target
//! directory of its own:
//! `RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR=target/native cargo run --release -p
//! mpcflow-core --example storage_bound -- THREADS ROUNDS` (defaults 2 and 5).
use rayon::prelude::*;
use std::ops::{Add, Mul, Sub};
use std::time::Instant;

trait Real:
    Copy
    + Send
    + Sync
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + 'static
{
    fn f(x: f64) -> Self;
    fn d(self) -> f64;
    /// Truncation of a finite value in [0, 2³¹) (a cell coordinate).
    fn to_u32(self) -> u32;
}
impl Real for f64 {
    fn f(x: f64) -> Self {
        x
    }
    fn d(self) -> f64 {
        self
    }
    fn to_u32(self) -> u32 {
        // SAFETY: finite and in range (the caller's promise).
        unsafe { self.to_int_unchecked::<i32>() as u32 }
    }
}
impl Real for f32 {
    fn f(x: f64) -> Self {
        x as f32
    }
    fn d(self) -> f64 {
        self as f64
    }
    fn to_u32(self) -> u32 {
        // SAFETY: finite and in range (the caller's promise).
        unsafe { self.to_int_unchecked::<i32>() as u32 }
    }
}

/// Raw writes to disjoint slots from several threads (the sort's scatter, the collision's stores).
struct Ptr<T>(*mut T);
unsafe impl<T> Send for Ptr<T> {}
unsafe impl<T> Sync for Ptr<T> {}
impl<T> Ptr<T> {
    #[inline(always)]
    unsafe fn w(&self, i: usize, v: T) {
        *self.0.add(i) = v
    }
}

const DIMS: [u32; 3] = [40, 40, 200];
const LC: f64 = 1.25;

struct State<T: Real> {
    p: [Vec<T>; 3],
    v: [Vec<T>; 3],
    s: [Vec<T>; 6],
    cell: Vec<u32>,
    order: Vec<u32>,
    start: Vec<u32>,
    hist: Vec<Vec<u32>>,
}

fn lcg(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*s >> 11) as f64) / (1u64 << 53) as f64
}

impl<T: Real> State<T> {
    fn new(n: usize, jobs: usize) -> Self {
        let mut seed = 1u64;
        let len = DIMS.map(|d| d as f64 * LC);
        let p = std::array::from_fn(|k| (0..n).map(|_| T::f(lcg(&mut seed) * len[k])).collect());
        let v = std::array::from_fn(|_| {
            (0..n)
                .map(|_| T::f((lcg(&mut seed) + lcg(&mut seed) + lcg(&mut seed) - 1.5) * 0.6))
                .collect()
        });
        let nc = (DIMS[0] * DIMS[1] * DIMS[2]) as usize;
        let mut st = Self {
            p,
            v,
            s: std::array::from_fn(|_| vec![T::default(); n]),
            cell: vec![0; n],
            order: vec![0; n],
            start: vec![0; nc + 1],
            hist: vec![vec![0; nc]; jobs],
        };
        // Start sorted, as after a permutation.
        st.stream(jobs);
        st.sort(jobs);
        st.permute();
        st
    }

    /// The flight under a drive along z, periodic wrap, the cell index and the chunk's histogram.
    fn stream(&mut self, jobs: usize) {
        let n = self.cell.len();
        let len = DIMS.map(|d| T::f(d as f64 * LC));
        let dt = T::f(0.1);
        let adt = T::f(1e-4);
        let il = T::f(1.0 / LC);
        let zero = T::f(0.0);
        let chunk = n.div_ceil(jobs);
        let [x, y, z] = &mut self.p;
        let [vx, vy, vz] = &mut self.v;
        let (vx, vy) = (&*vx, &*vy);
        x.par_chunks_mut(chunk)
            .zip(y.par_chunks_mut(chunk))
            .zip(z.par_chunks_mut(chunk))
            .zip(vz.par_chunks_mut(chunk))
            .zip(vx.par_chunks(chunk).zip(vy.par_chunks(chunk)))
            .zip(self.cell.par_chunks_mut(chunk))
            .zip(self.hist.par_iter_mut())
            .for_each(|((((((x, y), z), vz), (vx, vy)), cell), hist)| {
                let n = x.len();
                let (y, z, vz, vx, vy, cell) = (
                    &mut y[..n],
                    &mut z[..n],
                    &mut vz[..n],
                    &vx[..n],
                    &vy[..n],
                    &mut cell[..n],
                );
                for i in 0..n {
                    let wrap = |q: T, l: T| {
                        let q = if q >= l { q - l } else { q };
                        if q < zero {
                            q + l
                        } else {
                            q
                        }
                    };
                    let nvz = vz[i] + adt;
                    let a = wrap(x[i] + vx[i] * dt, len[0]);
                    let b = wrap(y[i] + vy[i] * dt, len[1]);
                    let c = wrap(z[i] + nvz * dt, len[2]);
                    x[i] = a;
                    y[i] = b;
                    z[i] = c;
                    vz[i] = nvz;
                    let ix = ((a * il).to_u32() as i32).min(DIMS[0] as i32 - 1) as u32;
                    let iy = ((b * il).to_u32() as i32).min(DIMS[1] as i32 - 1) as u32;
                    let iz = ((c * il).to_u32() as i32).min(DIMS[2] as i32 - 1) as u32;
                    cell[i] = ix + DIMS[0] * (iy + DIMS[1] * iz);
                }
                hist.iter_mut().for_each(|h| *h = 0);
                for &c in cell.iter() {
                    hist[c as usize] += 1;
                }
            });
    }

    /// The counting sort's prefix (serial) and scatter into the order.
    fn sort(&mut self, jobs: usize) {
        let n = self.cell.len();
        let nc = self.start.len() - 1;
        let chunk = n.div_ceil(jobs);
        // Prefix over (cell, job); serial here (the engine's is parallel), same for both types.
        let mut off = 0u32;
        for c in 0..nc {
            self.start[c] = off;
            for j in 0..jobs {
                let h = self.hist[j][c];
                self.hist[j][c] = off;
                off += h;
            }
        }
        self.start[nc] = off;
        let ord = Ptr(self.order.as_mut_ptr());
        self.cell
            .par_chunks(chunk)
            .zip(self.hist.par_iter_mut())
            .enumerate()
            .for_each(|(j, (cell, hist))| {
                for (i, &c) in cell.iter().enumerate() {
                    let d = hist[c as usize];
                    hist[c as usize] = d + 1;
                    // SAFETY: the (cell, chunk) offsets cover disjoint ranges of [0, n).
                    unsafe { ord.w(d as usize, (j * chunk + i) as u32) };
                }
            });
    }

    /// Every array into cell order (a gather through the order), then the order is the identity.
    fn permute(&mut self) {
        let order = &self.order;
        let chunk = 1 << 14;
        let arrs: Vec<(&mut Vec<T>, &mut Vec<T>)> = self
            .p
            .iter_mut()
            .chain(self.v.iter_mut())
            .zip(self.s.iter_mut())
            .collect();
        for (src, dst) in arrs {
            dst.par_chunks_mut(chunk)
                .zip(order.par_chunks(chunk))
                .for_each(|(d, o)| {
                    for (d, &i) in d.iter_mut().zip(o) {
                        // SAFETY: the order is a permutation of [0, n).
                        *d = unsafe { *src.get_unchecked(i as usize) };
                    }
                });
            std::mem::swap(src, dst);
        }
        self.order
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, o)| *o = i as u32);
    }

    /// Each cell's particles read through the order, the centre of mass, mean velocity and angular
    /// momentum summed in f64, and a new velocity written back (a stand-in for the rule; cells
    /// beyond 24 particles, none at n = 10 in practice, keep their first 24).
    fn collide(&mut self) {
        let nc = self.start.len() - 1;
        let [x, y, z] = &self.p;
        let vp = [0, 1, 2].map(|k| Ptr(self.v[k].as_mut_ptr()));
        let start = &self.start;
        let order = &self.order;
        (0..nc).into_par_iter().with_min_len(512).for_each(|c| {
            let sl = &order[start[c] as usize..start[c + 1] as usize];
            let m = sl.len();
            if m == 0 {
                return;
            }
            let mut buf = [[0.0f64; 6]; 24];
            let mut u = [0.0f64; 3];
            let mut rc = [0.0f64; 3];
            for (q, &i) in sl.iter().enumerate().take(24) {
                let i = i as usize;
                let r = [x[i].d(), y[i].d(), z[i].d()];
                // SAFETY: a slot belongs to one cell, and a cell to one task.
                let v = unsafe { [0, 1, 2].map(|k| (*vp[k].0.add(i)).d()) };
                for k in 0..3 {
                    u[k] += v[k];
                    rc[k] += r[k];
                }
                buf[q] = [r[0], r[1], r[2], v[0], v[1], v[2]];
            }
            let inv = 1.0 / m as f64;
            let mut l = [0.0f64; 3];
            for b in buf.iter().take(m) {
                let r = [b[0] - rc[0] * inv, b[1] - rc[1] * inv, b[2] - rc[2] * inv];
                l[0] += r[1] * b[5] - r[2] * b[4];
                l[1] += r[2] * b[3] - r[0] * b[5];
                l[2] += r[0] * b[4] - r[1] * b[3];
            }
            let w = l.map(|a| a * 1e-3);
            for (q, &i) in sl.iter().enumerate().take(24) {
                let b = buf[q];
                let r = [b[0] - rc[0] * inv, b[1] - rc[1] * inv, b[2] - rc[2] * inv];
                let o = [
                    w[1] * r[2] - w[2] * r[1],
                    w[2] * r[0] - w[0] * r[2],
                    w[0] * r[1] - w[1] * r[0],
                ];
                for k in 0..3 {
                    let nv = 2.0 * u[k] * inv - b[3 + k] + o[k];
                    // SAFETY: as above.
                    unsafe { vp[k].w(i as usize, T::f(nv)) };
                }
            }
        });
    }

    fn step(&mut self, k: usize, jobs: usize, t: &mut [f64; 3]) {
        let a = Instant::now();
        self.stream(jobs);
        let b = Instant::now();
        self.sort(jobs);
        if k.is_multiple_of(4) {
            self.permute();
        }
        let c = Instant::now();
        self.collide();
        let d = Instant::now();
        t[0] += (b - a).as_secs_f64();
        t[1] += (c - b).as_secs_f64();
        t[2] += (d - c).as_secs_f64();
    }
}

fn main() {
    let threads: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(2);
    let rounds: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(5);
    let n = 2_500_000usize;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let jobs = threads;
        let mut a = State::<f64>::new(n, jobs);
        let mut b = State::<f32>::new(n, jobs);
        let mut k = 1usize;
        let mut ta = [0.0; 3];
        let mut tb = [0.0; 3];
        // warm-up
        for _ in 0..4 {
            a.step(k, jobs, &mut [0.0; 3]);
            b.step(k, jobs, &mut [0.0; 3]);
            k += 1;
        }
        let mut ka = k;
        let mut kb = k;
        for r in 0..rounds {
            let order: [bool; 2] = if r % 2 == 0 { [false, true] } else { [true, false] };
            for which in order {
                for _ in 0..4 {
                    if which {
                        b.step(kb, jobs, &mut tb);
                        kb += 1;
                    } else {
                        a.step(ka, jobs, &mut ta);
                        ka += 1;
                    }
                }
            }
        }
        let ps = (n * 4 * rounds) as f64;
        let f = |t: [f64; 3]| t.map(|x| x / ps * 1e9);
        let (fa, fb) = (f(ta), f(tb));
        println!(
            "threads {threads}: f64 stream {:.2} sort+perm {:.2} collide-traffic {:.2} total {:.2} | f32 {:.2} {:.2} {:.2} total {:.2} ns/particle-step",
            fa[0], fa[1], fa[2], fa.iter().sum::<f64>(), fb[0], fb[1], fb[2], fb.iter().sum::<f64>()
        );
    });
}
