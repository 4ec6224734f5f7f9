//! Each ghost collision of the colloid conserves the total momentum and the total angular momentum
//! of fluid + sphere about a fixed point (AT+a), to rounding.

use mpcflow_core::cell::{collide_cell, CellScratch};
use mpcflow_core::colloid::{colloid_ghost_rng, cross, Colloid, ColloidMode};
use mpcflow_core::ghosts::{fill_ghosts, CandidateBox};
use mpcflow_core::rng::PoissonTable;
use mpcflow_core::CollisionRule;

fn lcg(s: &mut u64) -> f64 {
    *s = s
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*s >> 11) as f64) / (1u64 << 53) as f64
}

#[test]
fn ghost_collisions_conserve_total_momentum_and_angular_momentum() {
    let mut c = Colloid::new(1.7, 10.0, ColloidMode::Free, [3.1, 2.2, 5.3]).unwrap();
    c.velocity = [0.02, -0.03, 0.05];
    c.omega = [0.04, -0.01, 0.02];
    let rng = colloid_ghost_rng(5, 9);
    let mut seed = 17u64;
    let mut tested = 0;
    let count = PoissonTable::new(10.0);
    for cell_id in 0..400u32 {
        // Cells around the sphere's surface.
        let corner = [
            c.position[0] - 2.2 + 3.4 * lcg(&mut seed),
            c.position[1] - 2.2 + 3.4 * lcg(&mut seed),
            c.position[2] - 2.2 + 3.4 * lcg(&mut seed),
        ];
        let mut cell = CellScratch::default();
        let mut world = Vec::new();
        for _ in 0..12 {
            let rel = [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)];
            let p = [corner[0] + rel[0], corner[1] + rel[1], corner[2] + rel[2]];
            let d = [
                p[0] - c.position[0],
                p[1] - c.position[1],
                p[2] - c.position[2],
            ];
            if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < c.radius * c.radius {
                continue; // fluid particles are outside the sphere
            }
            let v = [
                lcg(&mut seed) - 0.5,
                lcg(&mut seed) - 0.5,
                lcg(&mut seed) - 0.5,
            ];
            let r = [
                lcg(&mut seed) - 0.5,
                lcg(&mut seed) - 0.5,
                lcg(&mut seed) - 0.5,
            ];
            cell.push(rel, v, r);
            world.push(p);
        }
        let real = cell.len();
        let mut offsets = Vec::new();
        let centre = c.position;
        let ghosts = fill_ghosts(
            &mut cell,
            Some(&mut offsets),
            cell_id,
            corner,
            &CandidateBox::cell(1.0),
            &c.surface([0.0; 3], c.velocity),
            |p| [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]],
            &count,
            1.0,
            &rng,
        );
        if ghosts == 0 || real == 0 {
            continue;
        }
        let before = cell.v.clone();
        collide_cell(CollisionRule::AtPlusA, &mut cell);
        // Fluid changes, and what the sphere receives (momentum; angular momentum about its centre).
        let mut dp_fluid = [0.0; 3];
        let mut dl_fluid = [0.0; 3];
        for i in 0..real {
            let dv = [0, 1, 2].map(|k| cell.v[i][k] - before[i][k]);
            let l = cross(world[i], dv);
            for k in 0..3 {
                dp_fluid[k] += dv[k];
                dl_fluid[k] += l[k];
            }
        }
        let mut dp_sphere = [0.0; 3];
        let mut dl_centre = [0.0; 3];
        for (g, d) in (real..cell.len()).zip(&offsets) {
            let dv = [0, 1, 2].map(|k| cell.v[g][k] - before[g][k]);
            let l = cross(*d, dv);
            for k in 0..3 {
                dp_sphere[k] += dv[k];
                dl_centre[k] += l[k];
            }
        }
        // The sphere's angular momentum about the origin changes by X × ΔP + ΔL_centre.
        let orbital = cross(c.position, dp_sphere);
        for k in 0..3 {
            assert!((dp_fluid[k] + dp_sphere[k]).abs() < 1e-12, "momentum");
            let dl = dl_fluid[k] + orbital[k] + dl_centre[k];
            assert!(dl.abs() < 1e-9, "cell {cell_id}: total dL = {dl}");
        }
        tested += 1;
    }
    assert!(tested > 50, "only {tested} cells had both fluid and ghosts");
}

/// The collision pass with the colloid (its overlapped cells collided implicitly in the sphere's
/// motion, `colloid_collide`) conserves, over all those cells together, the momentum of fluid +
/// sphere and their angular momentum about a fixed point, for each mode.
#[test]
fn implicit_sphere_collision_conserves_momentum_and_angular_momentum() {
    use mpcflow_core::collide::{collide_all, CollisionPass};
    use mpcflow_core::colloid::ColloidView;
    use mpcflow_core::geometry::PeriodicBox;
    use mpcflow_core::grid::{CellSort, Grid};
    use mpcflow_core::par;
    use mpcflow_core::stream::{stream_and_bin, Domain};
    use mpcflow_core::{Drive, Params, Simulation};

    let len = [10.0; 3];
    for mode in [
        ColloidMode::Free,
        ColloidMode::Constrained,
        ColloidMode::Fixed,
    ] {
        let params = Params::new(1.0, 10.0, 0.1, 1.0, 1.0).unwrap();
        let mut sim =
            Simulation::periodic_box(params, CollisionRule::AtPlusA, len, Drive::default(), 8)
                .unwrap();
        sim.add_colloid(2.0, [5.1, 4.9, 5.2], mode, [0.0; 3])
            .unwrap();
        if mode != ColloidMode::Fixed {
            let v = if mode == ColloidMode::Free {
                [0.05, -0.04, 0.03]
            } else {
                [0.0, 0.0, 0.03]
            };
            sim.set_colloid_motion(v, [0.04, 0.02, -0.05]).unwrap();
        }
        sim.run(2).unwrap();
        let colloid = *sim.colloid().unwrap();
        let mut parts = sim.particles().clone();
        let grid = Grid::new(1.0, [10, 10, 10]);
        let domain = Domain::Box(PeriodicBox::new(len, 1.0).unwrap());
        let view = ColloidView {
            colloid,
            periodic: [true; 3],
            len,
            margin: 0.01,
        };
        let mut sort = CellSort::default();
        sort.prepare(parts.len(), grid.cell_count(), par::threads());
        let shift = grid.random_shift(8, 5);
        let streamed = stream_and_bin(
            &mut parts,
            &mut sort,
            &domain,
            &grid,
            shift,
            &Drive::default(),
            0.1,
            1.0,
            Some(&view),
        )
        .unwrap();
        sort.index();
        sort.reorder(&mut parts); // storage order = cell order: cell_start indexes the arrays
        let mut after_stream = streamed.near.unwrap().colloid;
        after_stream.position = after_stream.position.map(|x| PeriodicBox::wrap(x, 10.0));
        let view = ColloidView {
            colloid: after_stream,
            ..view
        };
        // Sums over the particles within 4.5 of the centre: every cell the sphere overlaps, and no
        // cell that wraps around the box (the centre is ~5 from every face).
        let moments = |p: &mpcflow_core::fluid::Particles| {
            let (mut mom, mut ang) = ([0.0; 3], [0.0; 3]);
            for c in 0..grid.cell_count() {
                let (s, e) = (sort.cell_start[c] as usize, sort.cell_start[c + 1] as usize);
                let corner = grid.cell_corner(grid.cell_coords(c), shift);
                let mid = corner.map(|x| x + 0.5);
                let d = [0, 1, 2].map(|k| mid[k] - after_stream.position[k]);
                if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() > 4.5 {
                    continue;
                }
                for i in s..e {
                    let rel = grid.locate([p.x[i], p.y[i], p.z[i]], shift).rel;
                    let x = [0, 1, 2].map(|k| corner[k] + rel[k]);
                    let v = [p.vx[i], p.vy[i], p.vz[i]];
                    let l = cross(x, v);
                    for k in 0..3 {
                        mom[k] += v[k];
                        ang[k] += l[k];
                    }
                }
            }
            (mom, ang)
        };
        let (p0, l0) = moments(&parts);
        let took = collide_all(
            &mut parts,
            &sort.cell_start,
            &sort.order,
            &CollisionPass {
                grid: &grid,
                shift,
                params: &params,
                rule: CollisionRule::AtPlusA,
                seed: 8,
                step: 5,
                wall: None,
                colloid: Some(&view),
            },
        );
        let (p1, l1) = moments(&parts);
        let dp = took.colloid.momentum;
        assert!(
            dp.iter().any(|x| x.abs() > 1e-3),
            "the sphere took an impulse"
        );
        let orbital = cross(after_stream.position, dp);
        for k in 0..3 {
            let p_err = p1[k] - p0[k] + dp[k];
            let l_err = l1[k] - l0[k] + orbital[k] + took.colloid.angular[k];
            assert!(p_err.abs() < 1e-10, "{mode:?}: momentum {p_err}");
            assert!(l_err.abs() < 1e-9, "{mode:?}: angular momentum {l_err}");
        }
    }
}
