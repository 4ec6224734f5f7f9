//! Invariants of whole passes on a real fluid: every cell of a collision pass conserves momentum
//! and (AT+a) angular momentum about its centre of mass; AT−a does not; the state after a run is
//! bit-for-bit the same for 1 and 2 threads.

use mpcflow_core::collide::{collide_all, CollisionPass};
use mpcflow_core::fluid::Particles;
use mpcflow_core::grid::{CellSort, Grid};
use mpcflow_core::par;
use mpcflow_core::stream::{stream_and_bin, Domain};
use mpcflow_core::{CollisionRule, Drive, Params, Simulation};
use nalgebra::Vector3;

/// Per-cell momentum and angular momentum about the cell's centre of mass.
fn cell_moments(
    p: &Particles,
    start: &[u32],
    grid: &Grid,
    shift: [f64; 3],
) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    (0..start.len() - 1)
        .map(|c| {
            let (s, e) = (start[c] as usize, start[c + 1] as usize);
            let rel: Vec<Vector3<f64>> = (s..e)
                .map(|i| Vector3::from(grid.locate([p.x[i], p.y[i], p.z[i]], shift).rel))
                .collect();
            let v: Vec<Vector3<f64>> = (s..e)
                .map(|i| Vector3::new(p.vx[i], p.vy[i], p.vz[i]))
                .collect();
            let n = (e - s).max(1) as f64;
            let rc: Vector3<f64> = rel.iter().sum::<Vector3<f64>>() / n;
            let mom: Vector3<f64> = v.iter().sum();
            let ang: Vector3<f64> = rel.iter().zip(&v).map(|(r, v)| (r - rc).cross(v)).sum();
            (mom, ang)
        })
        .collect()
}

fn sorted_fluid(rule: CollisionRule, n: f64) -> (Simulation, Particles, CellSort, Grid, [f64; 3]) {
    let params = Params::new(1.0, n, 0.1, 1.0, 1.0).unwrap();
    let mut sim =
        Simulation::periodic_box(params, rule, [6.0, 5.0, 4.0], Drive::default(), 3).unwrap();
    sim.run(3).unwrap();
    let mut parts = sim.particles().clone();
    let grid = Grid::new(1.0, [6, 5, 4]);
    let domain =
        Domain::Box(mpcflow_core::geometry::PeriodicBox::new([6.0, 5.0, 4.0], 1.0).unwrap());
    let mut sort = CellSort::default();
    sort.prepare(parts.len(), grid.cell_count(), par::threads());
    let shift = grid.random_shift(3, 17);
    stream_and_bin(
        &mut parts,
        &mut sort,
        &domain,
        &grid,
        shift,
        &Drive::default(),
        0.1,
        1.0,
        None,
    )
    .unwrap();
    sort.index();
    sort.reorder(&mut parts); // storage order = cell order: cell_start indexes the arrays
    (sim, parts, sort, grid, shift)
}

#[test]
fn each_cell_conserves_momentum_and_angular_momentum_with_at_plus_a() {
    // n = 3 gives many cells with 0, 1 and 2 particles as well as full ones.
    for n in [3.0, 10.0] {
        let (sim, mut parts, sort, grid, shift) = sorted_fluid(CollisionRule::AtPlusA, n);
        let before = cell_moments(&parts, &sort.cell_start, &grid, shift);
        collide_all(
            &mut parts,
            &sort.cell_start,
            &sort.order,
            &CollisionPass {
                grid: &grid,
                shift,
                params: sim.params(),
                rule: CollisionRule::AtPlusA,
                seed: 3,
                step: 17,
                wall: None,
                colloid: None,
            },
        );
        let after = cell_moments(&parts, &sort.cell_start, &grid, shift);
        for (c, ((p0, l0), (p1, l1))) in before.iter().zip(&after).enumerate() {
            assert!(
                (p1 - p0).norm() <= 1e-12 * (1.0 + p0.norm()),
                "cell {c}: momentum"
            );
            assert!(
                (l1 - l0).norm() <= 1e-9 * (1.0 + l0.norm()),
                "cell {c}: dL = {}",
                (l1 - l0).norm()
            );
        }
    }
}

#[test]
fn at_minus_a_changes_cell_angular_momentum() {
    let (sim, mut parts, sort, grid, shift) = sorted_fluid(CollisionRule::AtMinusA, 10.0);
    let before = cell_moments(&parts, &sort.cell_start, &grid, shift);
    collide_all(
        &mut parts,
        &sort.cell_start,
        &sort.order,
        &CollisionPass {
            grid: &grid,
            shift,
            params: sim.params(),
            rule: CollisionRule::AtMinusA,
            seed: 3,
            step: 17,
            wall: None,
            colloid: None,
        },
    );
    let after = cell_moments(&parts, &sort.cell_start, &grid, shift);
    let changed = before
        .iter()
        .zip(&after)
        .filter(|((_, l0), (_, l1))| (l1 - l0).norm() > 1e-3)
        .count();
    assert!(
        changed > before.len() / 2,
        "only {changed} of {} cells changed",
        before.len()
    );
    for ((p0, _), (p1, _)) in before.iter().zip(&after) {
        assert!((p1 - p0).norm() <= 1e-12 * (1.0 + p0.norm()));
    }
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    let params = Params::new(1.25, 10.0, 0.1, 1.0, 1.0).unwrap();
    let drive = Drive {
        body_force: [1e-3, 0.0, 2e-3],
        kolmogorov: None,
    };
    let run = |threads| {
        let mut s =
            Simulation::periodic_box(params, CollisionRule::AtPlusA, [5.0, 6.25, 7.5], drive, 42)
                .unwrap();
        s.set_threads(Some(threads)).unwrap();
        s.run(25).unwrap();
        (s.positions_by_id(), s.velocities_by_id())
    };
    let one = run(1);
    let two = run(2);
    let bits = |v: &Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one.0), bits(&two.0));
    assert_eq!(bits(&one.1), bits(&two.1));
}
