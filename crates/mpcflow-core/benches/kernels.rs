//! Criterion benches of each pass of the MPCD step and of the whole step, at ~1e5 and ~2.5e6
//! particles (AT+a, lc = 1, n = 10, Δt = 0.1). Throughput is reported in particles.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mpcflow_core::collide::{collide_all, CollisionPass};
use mpcflow_core::grid::{CellSort, Grid};
use mpcflow_core::par;
use mpcflow_core::rng::{CounterRng, Stream};
use mpcflow_core::stream::{stream_and_bin, Domain};
use mpcflow_core::{CollisionRule, Drive, Params, Simulation};

/// Boxes of 10 × 10 × 100 cells (1e5 particles) and 50 × 50 × 100 cells (2.5e6 particles).
const SIZES: [(&str, [f64; 3]); 2] = [("1e5", [10.0, 10.0, 100.0]), ("2.5e6", [50.0, 50.0, 100.0])];

fn fluid(box_len: [f64; 3]) -> Simulation {
    let p = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
    let mut s =
        Simulation::periodic_box(p, CollisionRule::AtPlusA, box_len, Drive::default(), 1).unwrap();
    s.run(2).unwrap();
    s
}

fn passes(c: &mut Criterion) {
    let mut g = c.benchmark_group("pass");
    g.sample_size(10);
    for (name, box_len) in SIZES {
        let sim = fluid(box_len);
        let n = sim.particle_count();
        g.throughput(Throughput::Elements(n as u64));
        let grid = Grid::new(1.0, [0, 1, 2].map(|a| box_len[a] as usize));
        let domain = Domain::Box(mpcflow_core::geometry::PeriodicBox::new(box_len, 1.0).unwrap());
        let mut parts = sim.particles().clone();
        let mut sort = CellSort::default();
        sort.prepare(n, grid.cell_count(), par::threads());
        let shift = grid.random_shift(1, 5);
        let drive = Drive::default();
        g.bench_function(BenchmarkId::new("stream_and_bin", name), |b| {
            b.iter(|| {
                stream_and_bin(
                    &mut parts, &mut sort, &domain, &grid, shift, &drive, 0.0, 1.0, None,
                )
                .unwrap()
            })
        });
        g.bench_function(BenchmarkId::new("sort", name), |b| {
            b.iter(|| {
                // The histograms are consumed by the sort; rebuild them outside the sort's share
                // by a zero-length stream (dt = 0 leaves the particles in place).
                stream_and_bin(
                    &mut parts, &mut sort, &domain, &grid, shift, &drive, 0.0, 1.0, None,
                )
                .unwrap();
                sort.index();
            })
        });
        // The collision's own sorted state (so that it does not depend on which benches ran
        // before it, e.g. under a filter): stream, index and permute the arrays into cell order.
        stream_and_bin(
            &mut parts, &mut sort, &domain, &grid, shift, &drive, 0.1, 1.0, None,
        )
        .unwrap();
        sort.index();
        sort.reorder(&mut parts);
        let params = *sim.params();
        g.bench_function(BenchmarkId::new("collide", name), |b| {
            b.iter(|| {
                let pass = CollisionPass {
                    grid: &grid,
                    shift,
                    params: &params,
                    rule: CollisionRule::AtPlusA,
                    seed: 1,
                    step: 9,
                    wall: None,
                    colloid: None,
                };
                collide_all(&mut parts, &sort.cell_start, &sort.order, &pass)
            })
        });
    }
    g.finish();
}

fn whole_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    g.sample_size(10);
    for (name, box_len) in SIZES {
        let mut sim = fluid(box_len);
        g.throughput(Throughput::Elements(sim.particle_count() as u64));
        g.bench_function(BenchmarkId::new("at+a", name), |b| {
            b.iter(|| sim.run(1).unwrap())
        });
    }
    g.finish();
}

/// The thermal draws alone: three normals per slot (the collision's random numbers).
fn random_numbers(c: &mut Criterion) {
    let mut g = c.benchmark_group("rng");
    let n = 2_500_000u64;
    g.throughput(Throughput::Elements(n));
    g.sample_size(10);
    let rng = CounterRng::new(1, 7, Stream::CollisionVelocity);
    g.bench_function("normal3", |b| {
        b.iter(|| {
            let mut s = [0.0; 3];
            for i in 0..n {
                let v = rng.normal3(i);
                s[0] += v[0];
                s[1] += v[1];
                s[2] += v[2];
            }
            s
        })
    });
    let mut out = vec![[0.0; 3]; 1024];
    g.bench_function("normal3_run", |b| {
        b.iter(|| {
            for first in (0..n as u32).step_by(1024) {
                let len = (n as usize - first as usize).min(1024);
                rng.normal3_run(first, &mut out[..len]);
            }
            out[0]
        })
    });
    g.bench_function("ars_block", |b| {
        b.iter(|| {
            let mut s = 0u32;
            for i in 0..n {
                let w = rng.block(i, 0);
                s ^= w[0] ^ w[1] ^ w[2];
            }
            s
        })
    });
    g.finish();
}

criterion_group!(benches, passes, whole_step, random_numbers);
criterion_main!(benches);
