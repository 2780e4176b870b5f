//! The free flight of a walk through a gap's slabs, shared by the estimators that walk
//! (`unidirectional`, `random_walk`): where the walk is, and how it moves to its next
//! collision or to the gap's boundary.

use glam::Vec3;

use crate::medium::Flight;
use crate::rng::Sampler;
use crate::stack::Stack;
use crate::Rgb;

/// Where a walk is inside a gap: slab index (may be -1 or `count` at the boundaries), depth
/// `z` from the top of the gap and the depth of the top of the current slab.
#[derive(Clone, Copy, Debug)]
pub struct Pos {
    pub gap: usize,
    pub slab: i32,
    pub z: f32,
    pub slab_top: f32,
}

pub enum Event {
    Scatter,
    /// Reached the top (`up`) or bottom boundary of the gap.
    Boundary {
        up: bool,
    },
}

impl Pos {
    pub fn enter(stack: &Stack, gap: usize, from_top: bool) -> Pos {
        let g = &stack.gaps[gap];
        if from_top {
            Pos {
                gap,
                slab: 0,
                z: 0.0,
                slab_top: 0.0,
            }
        } else {
            let last = g.count as i32 - 1;
            let top = if last >= 0 {
                g.thickness - stack.slabs_of(gap)[last as usize].thickness
            } else {
                0.0
            };
            Pos {
                gap,
                slab: last,
                z: g.thickness,
                slab_top: top,
            }
        }
    }

    /// Free flight along `dir` from the current position, slab by slab, each chromatic slab's
    /// channel chosen by `Slab::mixture`.
    pub fn fly(&mut self, stack: &Stack, dir: Vec3, beta: &mut Rgb, rng: &mut Sampler) -> Event {
        let slabs = stack.slabs_of(self.gap);
        let up = dir.z > 0.0;
        let cos = dir.z.abs();
        loop {
            if self.slab < 0 || self.slab >= slabs.len() as i32 {
                return Event::Boundary { up };
            }
            let s = &slabs[self.slab as usize];
            let depth = if up {
                self.z - self.slab_top
            } else {
                self.slab_top + s.thickness - self.z
            };
            let len = depth.max(0.0) / cos;
            match s.fly(len, s.mixture(*beta), dir, rng.next2()) {
                Flight::Scatter { t, weight } => {
                    *beta *= weight;
                    let dz = (t * cos).min(depth);
                    self.z += if up { -dz } else { dz };
                    return Event::Scatter;
                }
                Flight::Pass { weight } => {
                    *beta *= weight;
                    if up {
                        self.slab -= 1;
                        if self.slab >= 0 {
                            self.slab_top -= slabs[self.slab as usize].thickness;
                        }
                        self.z = self.slab_top
                            + if self.slab >= 0 {
                                slabs[self.slab as usize].thickness
                            } else {
                                0.0
                            };
                    } else {
                        self.slab_top += s.thickness;
                        self.slab += 1;
                        self.z = self.slab_top;
                    }
                }
            }
        }
    }
}
