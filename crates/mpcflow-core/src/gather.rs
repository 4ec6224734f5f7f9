//! What the collision reads and gives back: the particle arrays as a pass sees them
//! ([`ParticleView`]), where a cell's thermal draws come from ([`ThermalDraws`]), the gathering of a
//! cell's fluid particles with the wall's and the colloid's ghosts into its scratch ([`Gather`]),
//! and what the ghosts took up ([`CollisionTransfer`]).

use crate::cell::{relative_to_corner, CellScratch, Period};
use crate::colloid::{ColloidView, Impulse, SphereSurface};
use crate::geometry::Cylinder;
use crate::ghosts::{fill_ghosts, CandidateBox, WallCut};
use crate::grid::Grid;
use crate::par;
use crate::rng::{CounterRng, PoissonTable};

/// What the collision pass gave to the wall's ghosts and to the colloid's ghosts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CollisionTransfer {
    pub wall: [f64; 3],
    pub colloid: Impulse,
    /// The first particle (id, cell) whose velocity came out non-finite, if any (NaN watch).
    pub non_finite: Option<(u32, u32)>,
    /// Wall seconds spent on the cells the colloid overlaps (part of the pass).
    pub sphere_seconds: f64,
}

/// The random streams and solids from which a cell's collision scratch is gathered.
pub(crate) struct Gather<'a> {
    pub grid: &'a Grid,
    pub shift: [f64; 3],
    /// The Poisson table of the colloid's ghost candidates per cell (mean n; the wall's cut columns
    /// have their own, see [`WallCut`]).
    pub ghost_count: PoissonTable,
    pub period: Period,
    pub sigma: f64,
    pub rng: CounterRng,
    pub wall_rng: CounterRng,
    pub colloid_rng: CounterRng,
    pub wall: Option<(&'a Cylinder, &'a WallCut)>,
}

/// The particle arrays as the collision sees them: positions and ids read-only, velocities
/// through [`par::SharedVelocities`] (each slot touched only by the job that owns its cell).
#[derive(Clone, Copy)]
pub(crate) struct ParticleView<'a> {
    pub pos: [&'a [f64]; 3],
    pub vel: par::SharedVelocities,
    pub id: &'a [u32],
}

/// Where [`Gather::cell`] takes the fluid particles' thermal draws from. A particle's draws are
/// keyed on its slot in the step's sort order (a function of the state, like the particle's id,
/// but known without reading the ids).
#[derive(Clone, Copy)]
pub(crate) enum ThermalDraws<'a> {
    /// Already drawn, with the neighbours' (the draws' window of [`collide_all`]).
    Given(&'a [[f64; 3]]),
    /// Drawn here, for the cell's slots from this one on.
    FromSlot(usize),
}

impl Gather<'_> {
    /// Fill `cell` with the fluid particles in `slots` of cell `c` (their thermal draws included:
    /// drawn here, or given as `normals`, the same numbers drawn with their neighbours' in
    /// [`collide_all`]), the wall's ghosts if the wall cuts the cell, and the colloid's ghosts when
    /// `sphere` is given (its view and surface motion; their offsets from the centre go to
    /// `offsets`). Returns where the wall's ghosts end and the colloid's begin.
    #[allow(clippy::too_many_arguments)]
    pub fn cell(
        &self,
        cell: &mut CellScratch,
        offsets: &mut Vec<[f64; 3]>,
        c: usize,
        parts: ParticleView,
        slots: &[u32],
        normals: ThermalDraws,
        sphere: Option<(&ColloidView, &SphereSurface)>,
    ) -> usize {
        let coords = self.grid.cell_coords(c);
        let corner = self.grid.cell_corner(coords, self.shift);
        cell.clear();
        offsets.clear();
        let [x, y, z] = parts.pos;
        let mut draws = [[0.0; 3]; 16];
        for (k, group) in slots.chunks(16).enumerate() {
            let m = group.len();
            let g = match normals {
                ThermalDraws::Given(given) => &given[16 * k..16 * k + m],
                ThermalDraws::FromSlot(first) => {
                    // Slots are below the particle count, itself below 2³².
                    self.rng
                        .normal3_run((first + 16 * k) as u32, &mut draws[..m]);
                    &draws[..m]
                }
            };
            for (&i, g) in group.iter().zip(g.iter()) {
                let i = i as usize;
                let rel = relative_to_corner([x[i], y[i], z[i]], corner, &self.period);
                let s = self.sigma;
                // SAFETY: the slots of this cell belong to the calling job alone.
                let v = unsafe { parts.vel.get(i) };
                cell.push(rel, v, [s * g[0], s * g[1], s * g[2]]);
            }
        }
        if let Some((wall, cut)) = self
            .wall
            .filter(|(_, cut)| cut.is_cut(coords[0], coords[1]))
        {
            let column = cut.column(coords[0], coords[1]);
            fill_ghosts(
                cell,
                None,
                c as u32,
                corner,
                &column.candidates,
                wall,
                |p| p,
                &column.count,
                self.sigma,
                &self.wall_rng,
            );
        }
        let wall_end = cell.len();
        if let Some((col, surface)) = sphere {
            let centre = col.colloid.position;
            fill_ghosts(
                cell,
                Some(offsets),
                c as u32,
                corner,
                &CandidateBox::cell(self.grid.lc),
                surface,
                |p| col.offset(p, centre),
                &self.ghost_count,
                self.sigma,
                &self.colloid_rng,
            );
        }
        wall_end
    }
}
