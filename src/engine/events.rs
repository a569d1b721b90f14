//! The engine's event handlers: a cell crossing, a wall hit, a pair collision,
//! and the rescan of the faces that slide under Lees–Edwards.

use super::boundary::{Boundary, WallHit};
use super::field::Field;
use super::lists::Search;
use super::memory::prefetch;
use super::{CollisionRecord, Engine, Failure, Next, Observer, Particle, Surface, WallRecord, HOP};
use crate::physics::collision::{contact_velocity, Partner};
use crate::physics::Vec3;

impl<B: Boundary, S: Surface, F: Field, N: Search> Engine<B, S, F, N> {
    /// Time until `p` leaves its cell, and through which face.
    #[inline]
    pub(super) fn crossing(&self, p: &Particle) -> (f64, Next) {
        let c = self.grid.coords(p.cell as usize);
        let mut best = (f64::INFINITY, Next::Idle);
        for (d, (&cell, &w)) in c.iter().zip(&self.grid.width).enumerate() {
            let v = p.v[d];
            if F::PRESENT && d == 2 {
                // parabolic in z: the upper face if reached, else the lower one
                let (lo, hi) = (cell as f64 * w, (cell + 1) as f64 * w);
                let up_t = self.field.time_to_level(p.r.z, v, hi, true);
                let (dt, up) = if up_t.is_finite() {
                    (up_t, true)
                } else {
                    (self.field.time_to_level(p.r.z, v, lo, false), false)
                };
                if dt < best.0 {
                    best = (dt, Next::Crossing { dim: 2, up });
                }
                continue;
            }
            let (face, up) = if v > 0.0 {
                ((cell + 1) as f64 * w, true)
            } else if v < 0.0 {
                (cell as f64 * w, false)
            } else {
                continue;
            };
            let dt = ((face - p.r[d]) / v).max(0.0);
            if dt < best.0 {
                best = (dt, Next::Crossing { dim: d as u8, up });
            }
        }
        best
    }

    pub(super) fn cross(&mut self, i: usize, dim: usize, up: bool) {
        self.move_to_now(i);
        self.counters.crossings += 1;
        let old = self.particles[i].cell as usize;
        let mut c = self.grid.coords(old);
        let n = self.grid.n[dim];
        let p = &mut self.particles[i];
        // pin the crossed coordinate to the face: roundoff must not leave it behind
        let w = self.grid.width[dim];
        let leaves_box = if up { c[dim] + 1 == n } else { c[dim] == 0 };
        if leaves_box {
            if B::WALLS && dim == 2 {
                self.counters.wall_escapes += 1;
            }
            let v_before = p.v;
            let moved = self.boundary.reenter(dim, up, &mut p.r, &mut p.v, self.t);
            if p.v != v_before {
                self.counters.boundary_work += 0.5 * self.spheres.mass * (p.v.norm_squared() - v_before.norm_squared());
            }
            c[dim] = if up { 0 } else { n - 1 };
            p.r[dim] = if up { p.r[dim].max(0.0) } else { p.r[dim].min(n as f64 * w) };
            if moved {
                for (d, cell) in c.iter_mut().enumerate().filter(|&(d, _)| d != dim) {
                    *cell = self.grid.coord_of(d, p.r[d]);
                }
            }
        } else {
            c[dim] = if up { c[dim] + 1 } else { c[dim] - 1 };
            // exactly on the face crossed: roundoff must not leave it on the old side
            p.r[dim] = if up { c[dim] as f64 * w } else { (c[dim] + 1) as f64 * w };
        }
        let new = self.grid.index(c);
        p.cell = new as u32;
        self.grid.remove(i, old);
        self.grid.insert(i, new);
        self.predict(i);
    }

    /// The sliding faces moved by one cell: particles next to them see new cells.
    pub(super) fn rescan_sliding_faces(&mut self) -> Result<(), Failure> {
        self.epoch += 1;
        self.counters.rescans += 1;
        if !self.boundary.start_epoch(self.t) {
            return Err(Failure::PlateOutOfRange { t: self.t });
        }
        let [nx, ny, nz] = self.grid.n;
        let mut members = Vec::new();
        let top = self.boundary.lowest_top_layer(&self.grid, self.shell_radius).max(1);
        for z in std::iter::once(0).chain(top..nz) {
            for y in 0..ny {
                for x in 0..nx {
                    members.extend(self.grid.members(self.grid.index([x, y, z])));
                }
            }
        }
        for i in members {
            self.predict(i);
        }
        Ok(())
    }

    pub(super) fn collide_with_wall<O: Observer>(
        &mut self,
        i: usize,
        hit: WallHit,
        observer: &mut O,
    ) -> Result<(), Failure> {
        self.move_to_now(i);
        let p = self.particles[i];
        let Some((k, wall_velocity)) = self.boundary.wall_contact(hit, &p.r, self.t) else {
            self.predict(i);
            return Ok(());
        };
        let sigma = self.spheres.diameter;
        let g = p.v - wall_velocity;
        let v_contact = if S::ROUGH { contact_velocity(&k, &g, &self.spins[i], sigma) } else { g };
        let elastic = self.spheres.tc.is_some_and(|tc| self.t - self.last_collision[i] < tc);
        let kick = self.law.walls.kick(&k, &v_contact, sigma, Partner::Fixed, elastic);
        let m = self.spheres.mass;
        self.particles[i].v += kick.dv_i;
        if F::PRESENT {
            // gravity presses the particle onto the wall with g_n; it must leave at
            // least fast enough to rise HOP σ, or the next contact would come at once
            let g_n = -self.field.g() * k.z;
            let leaving = -k.dot(&(self.particles[i].v - wall_velocity));
            let least = (2.0 * g_n * HOP * sigma).max(0.0).sqrt();
            if g_n > 0.0 && leaving < least {
                let before = self.particles[i].v.norm_squared();
                self.particles[i].v -= (least - leaving) * k;
                self.counters.hop_kicks += 1;
                self.counters.hop_energy += 0.5 * m * (self.particles[i].v.norm_squared() - before);
            }
        }
        if S::ROUGH {
            self.spins[i] += kick.dw;
        }
        if !self.particles[i].v.iter().all(|x| x.is_finite()) {
            return Err(Failure::NonFinite { i, t: self.t });
        }
        // in the lab frame the plate does work U·Δp on the particle
        self.counters.boundary_work += m * wall_velocity.dot(&kick.dv_i);
        self.boundary.absorb(hit, -m * kick.dv_i, self.t);
        self.counters.wall_collisions += 1;
        self.particles[i].collisions += 1;
        let last = self.last_collision[i];
        self.last_collision[i] = self.t;
        observer.wall(&WallRecord {
            t: self.t,
            i,
            plate: hit.plate,
            sphere: hit.sphere,
            dp_plate: -m * kick.dv_i,
            energy_loss: m * kick.loss_per_mass,
            free_time: (last > f64::NEG_INFINITY).then_some(self.t - last),
            normal_speed: kick.vn,
        });
        self.predict(i);
        Ok(())
    }

    pub(super) fn collide<O: Observer>(&mut self, i: usize, j: usize, observer: &mut O) -> Result<(), Failure> {
        // j's queue key is set last, after both predictions
        self.queue.prefetch(j);
        if N::LISTS {
            prefetch(self.lists.head(j));
            prefetch(&self.centres[j]);
        }
        self.move_to_now(i);
        self.move_to_now(j);
        let (pi, pj) = (self.particles[i], self.particles[j]);
        let mut dr = pj.r - pi.r;
        let stored_dv = pj.v - pi.v;
        let mut dv = stored_dv;
        self.boundary.nearest_image(&mut dr, &mut dv, self.t);
        // velocity of j's image relative to j: a collision across a sliding face
        // exchanges energy with the boundary
        let image_velocity = dv - stored_dv;
        let distance = dr.norm();
        let sigma = self.spheres.diameter;
        let overlap = 1.0 - distance / sigma;
        if overlap > 1e-10 {
            self.counters.overlap_corrections += 1;
            if overlap > self.limits.overlap_tolerance {
                return Err(Failure::Overlap { i, j, relative: overlap, tolerance: self.limits.overlap_tolerance });
            }
        }
        self.counters.max_overlap = self.counters.max_overlap.max(overlap);
        let k = dr / distance;
        let g = -dv;
        let v_contact = if S::ROUGH { contact_velocity(&k, &g, &(self.spins[i] + self.spins[j]), sigma) } else { g };
        let elastic = self
            .spheres
            .tc
            .is_some_and(|tc| self.t - self.last_collision[i] < tc || self.t - self.last_collision[j] < tc);
        let kick = self.law.spheres.kick(&k, &v_contact, sigma, Partner::Sphere, elastic);
        self.particles[i].v += kick.dv_i;
        self.particles[j].v -= kick.dv_i;
        if S::ROUGH {
            self.spins[i] += kick.dw;
            self.spins[j] += kick.dw;
        }
        if !(self.particles[i].v.iter().all(|x| x.is_finite()) && self.particles[j].v.iter().all(|x| x.is_finite())) {
            return Err(Failure::NonFinite { i, t: self.t });
        }
        if image_velocity != Vec3::zeros() {
            self.counters.boundary_work += self.spheres.mass * image_velocity.dot(&kick.dv_i);
        }
        self.particles[i].collisions += 1;
        self.particles[j].collisions += 1;
        self.counters.collisions += 1;
        let free = |last: f64| (last > f64::NEG_INFINITY).then_some(self.t - last);
        let record = CollisionRecord {
            t: self.t,
            i,
            j,
            r_ij: -dr,
            dp_i: self.spheres.mass * kick.dv_i,
            energy_loss: self.spheres.mass * kick.loss_per_mass,
            free_time_i: free(self.last_collision[i]),
            free_time_j: free(self.last_collision[j]),
            normal_speed: kick.vn,
            sticks: S::ROUGH && kick.beta == self.law.spheres.beta0,
        };
        self.last_collision[i] = self.t;
        self.last_collision[j] = self.t;
        observer.collision(&record);
        self.predict(i);
        self.predict(j);
        Ok(())
    }
}
