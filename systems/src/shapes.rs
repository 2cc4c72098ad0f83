//! Geometry of the particle shapes: sizes from asphericity, areas and volumes, moments.

use crate::bodies::{Bodies, Kinematics, Spine};
use crate::components::{
    AngularVelocity, Ellipsoid, Orientation, ParticleIndex, Position, Species, Spherocylinder,
    Velocity,
};
use crate::space::Space;
use glam::DVec3;
use hecs::{Component, World};
use std::f64::consts::PI;

/// What every particle shape tells the engine.
pub trait Shape: Component + Copy {
    /// Largest distance from the center to any point of the particle.
    fn reach(&self) -> f64;
    /// Area (2D) or volume (3D).
    fn measure(&self) -> f64;
    /// The particle as the points within a radius of a segment through its center, if it is
    /// one.
    fn spine(&self) -> Option<Spine> {
        None
    }
}

impl Spherocylinder {
    /// A spherocylinder of cap diameter `diameter` and asphericity `alpha = L / D`.
    pub fn from_alpha(diameter: f64, alpha: f64) -> Self {
        Spherocylinder {
            diameter,
            spine_length: alpha * diameter,
        }
    }

    /// Asphericity `alpha = L / D`.
    pub fn alpha(&self) -> f64 {
        self.spine_length / self.diameter
    }

    /// Polar second moment per unit area about the center, `I_i` of the paper (the sum of the
    /// two principal moments per unit area).
    pub fn polar_moment_per_area(&self) -> f64 {
        let a = self.alpha();
        let r = 0.5 * self.diameter;
        r * r * (3.0 * PI + 24.0 * a + 6.0 * PI * a * a + 8.0 * a * a * a) / (6.0 * PI + 24.0 * a)
    }

    /// Moment of inertia about the center of a solid spherocylinder of mass `mass`:
    /// `m I_i`, with `I_i` the polar moment per unit area.
    pub fn moment_of_inertia(&self, mass: f64) -> f64 {
        mass * self.polar_moment_per_area()
    }

    /// `C = Delta I / I`: the anisotropy of the second moments, 0 for a disk.
    pub fn moment_anisotropy(&self) -> f64 {
        let a = self.alpha();
        (8.0 * a + 6.0 * PI * a * a + 8.0 * a * a * a)
            / (3.0 * PI + 24.0 * a + 6.0 * PI * a * a + 8.0 * a * a * a)
    }
}

impl Spherocylinder {
    /// Fraction of the perimeter whose polar angle (from the center, counter-clockwise from
    /// the spine) falls in each of `bins` equal bins of `[0, 2 pi)`.
    pub fn surface_by_polar_angle(&self, bins: usize) -> Vec<f64> {
        let (h, r) = (0.5 * self.spine_length, 0.5 * self.diameter);
        let mut weights = vec![0.0; bins];
        let mut add = |x: f64, y: f64, ds: f64| {
            let angle = <crate::space::Space2 as crate::space::Space>::polar_angle(
                glam::DVec2::X,
                glam::DVec2::new(x, y),
            );
            let k = ((angle / std::f64::consts::TAU * bins as f64) as usize).min(bins - 1);
            weights[k] += ds;
        };
        // Midpoint rule along the boundary: the two flat sides, then the two caps.
        // Fine enough that a bin's share is right to about 1e-5 of itself at 72 bins.
        let m = 400_000;
        let flat = 2.0 * h / m as f64;
        for k in 0..m {
            let x = -h + (k as f64 + 0.5) * flat;
            add(x, r, flat);
            add(x, -r, flat);
        }
        let arc = PI / m as f64;
        for k in 0..m {
            let phi = -0.5 * PI + (k as f64 + 0.5) * arc;
            add(h + r * phi.cos(), r * phi.sin(), r * arc);
            add(-h - r * phi.cos(), r * phi.sin(), r * arc);
        }
        let total: f64 = weights.iter().sum();
        weights.iter().map(|w| w / total).collect()
    }
}

impl Shape for Spherocylinder {
    fn reach(&self) -> f64 {
        0.5 * (self.spine_length + self.diameter)
    }
    fn measure(&self) -> f64 {
        self.diameter * self.diameter * (PI / 4.0 + self.alpha())
    }
    fn spine(&self) -> Option<Spine> {
        Some(Spine {
            radius: 0.5 * self.diameter,
            half_length: 0.5 * self.spine_length,
        })
    }
}

impl Ellipsoid {
    /// Prolate ellipsoid of asphericity `alpha = a_1/a_2 - 1` whose volume is that of a sphere
    /// of diameter `diameter` (the paper's length unit for `diameter = 1`).
    pub fn from_alpha(diameter: f64, alpha: f64) -> Self {
        let major = diameter * (1.0 + alpha).powf(2.0 / 3.0);
        let minor = diameter * (1.0 + alpha).powf(-1.0 / 3.0);
        Ellipsoid {
            semi_axes: DVec3::new(0.5 * major, 0.5 * minor, 0.5 * minor),
        }
    }

    /// Principal moments of inertia of a solid ellipsoid of mass `mass`, body frame.
    pub fn principal_inertia(&self, mass: f64) -> DVec3 {
        let b = self.semi_axes;
        DVec3::new(
            mass * (b.y * b.y + b.z * b.z) / 5.0,
            mass * (b.x * b.x + b.z * b.z) / 5.0,
            mass * (b.x * b.x + b.y * b.y) / 5.0,
        )
    }
}

impl Ellipsoid {
    /// Fraction of the surface area whose polar angle from the symmetry axis falls in each of
    /// `bins` equal bins of `[0, pi]` (the ellipsoid is one of revolution about body x).
    pub fn surface_by_polar_angle(&self, bins: usize) -> Vec<f64> {
        let (a, b) = (self.semi_axes.x, self.semi_axes.y);
        let mut weights = vec![0.0; bins];
        // The generating ellipse (a cos t, b sin t); area element 2 pi rho ds.
        let m = 400_000;
        let dt = PI / m as f64;
        for k in 0..m {
            let t = (k as f64 + 0.5) * dt;
            let (x, rho) = (a * t.cos(), b * t.sin());
            let ds = (a * a * t.sin().powi(2) + b * b * t.cos().powi(2)).sqrt() * dt;
            let angle = rho.atan2(x);
            let bin = ((angle / PI * bins as f64) as usize).min(bins - 1);
            weights[bin] += 2.0 * PI * rho * ds;
        }
        let total: f64 = weights.iter().sum();
        weights.iter().map(|w| w / total).collect()
    }
}

impl Shape for Ellipsoid {
    fn reach(&self) -> f64 {
        self.semi_axes.max_element()
    }
    fn measure(&self) -> f64 {
        4.0 / 3.0 * PI * self.semi_axes.x * self.semi_axes.y * self.semi_axes.z
    }
}

impl<S: Space> Bodies<S> {
    /// Arrays for every particle in the world that has shape `Sh`, in index order.
    ///
    /// Fails if the indices are not exactly `0..n`.
    pub fn from_world<Sh: Shape>(world: &World) -> Result<Self, String> {
        let mut rows: Vec<_> = world
            .query::<(
                &ParticleIndex,
                &Sh,
                &Species,
                &Position<S>,
                &Orientation<S>,
                &Velocity<S>,
                &AngularVelocity<S>,
            )>()
            .iter()
            .map(|(i, sh, sp, p, o, v, w)| (i.0, *sh, *sp, p.0, o.0, v.0, w.0))
            .collect();
        rows.sort_by_key(|r| r.0);
        for (k, r) in rows.iter().enumerate() {
            if r.0 as usize != k {
                return Err(format!(
                    "particle indices must be 0..{} without gaps, found {} at slot {k}",
                    rows.len(),
                    r.0
                ));
            }
        }
        Ok(Bodies {
            kin: Kinematics {
                pos: rows.iter().map(|r| r.3).collect(),
                orient: rows.iter().map(|r| r.4).collect(),
                vel: rows.iter().map(|r| r.5).collect(),
                omega: rows.iter().map(|r| r.6).collect(),
            },
            species: rows.iter().map(|r| r.2).collect(),
            reach: rows.iter().map(|r| r.1.reach()).collect(),
            measure: rows.iter().map(|r| r.1.measure()).collect(),
            spines: rows
                .iter()
                .map(|r| r.1.spine())
                .collect::<Option<_>>()
                .unwrap_or_default(),
        })
    }
}

/// Shape components of every particle, in index order.
pub fn shapes_in_order<Sh: Shape>(world: &World) -> Vec<Sh> {
    let mut rows: Vec<_> = world
        .query::<(&ParticleIndex, &Sh)>()
        .iter()
        .map(|(i, s)| (i.0, *s))
        .collect();
    rows.sort_by_key(|r| r.0);
    rows.into_iter().map(|r| r.1).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Second moments by direct integration over the shape (midpoint rule on a fine grid).
    fn numeric_moments(s: &Spherocylinder) -> (f64, f64, f64) {
        let r = 0.5 * s.diameter;
        let h = 0.5 * s.spine_length;
        let n = 1500;
        let (xmax, ymax) = (h + r, r);
        let (dx, dy) = (2.0 * xmax / n as f64, 2.0 * ymax / n as f64);
        let (mut area, mut ixx, mut iyy) = (0.0, 0.0, 0.0);
        for a in 0..n {
            let x = -xmax + (a as f64 + 0.5) * dx;
            for b in 0..n {
                let y = -ymax + (b as f64 + 0.5) * dy;
                let cx = x.clamp(-h, h);
                if (x - cx).powi(2) + y * y <= r * r {
                    area += dx * dy;
                    ixx += y * y * dx * dy;
                    iyy += x * x * dx * dy;
                }
            }
        }
        (area, (ixx + iyy) / area, (iyy - ixx) / area)
    }

    #[test]
    fn spherocylinder_moments_match_integration() {
        for (d, alpha) in [(1.0, 0.0), (1.0, 1.0), (1.4, 4.0), (1.0, 0.25)] {
            let s = Spherocylinder::from_alpha(d, alpha);
            let (area, polar, diff) = numeric_moments(&s);
            assert!((area - s.measure()).abs() / area < 2e-3, "area {alpha}");
            assert!(
                (polar - s.polar_moment_per_area()).abs() / polar < 2e-3,
                "I {alpha}"
            );
            let c = diff / polar;
            assert!((c - s.moment_anisotropy()).abs() < 2e-3, "C {alpha}: {c}");
        }
        assert_eq!(
            Spherocylinder::from_alpha(1.0, 0.0).moment_anisotropy(),
            0.0
        );
    }

    #[test]
    fn ellipsoid_inertia_matches_integration() {
        // Midpoint rule over the bounding box of a solid ellipsoid of unit density.
        let e = Ellipsoid::from_alpha(1.4, 0.7);
        let b = e.semi_axes;
        let n = 120;
        let h = b * (2.0 / n as f64);
        let (mut mass, mut moments) = (0.0, DVec3::ZERO);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let p = -b + h * DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5);
                    if (p / b).length_squared() <= 1.0 {
                        let dm = h.x * h.y * h.z;
                        mass += dm;
                        let q = p * p;
                        moments += DVec3::new(q.y + q.z, q.x + q.z, q.x + q.y) * dm;
                    }
                }
            }
        }
        let exact = e.principal_inertia(mass);
        assert!((mass - e.measure()).abs() / mass < 2e-3);
        for k in 0..3 {
            assert!(
                (moments[k] - exact[k]).abs() / exact[k] < 2e-3,
                "{moments} vs {exact}"
            );
        }
    }

    #[test]
    fn surface_fractions_are_uniform_for_round_shapes_and_sum_to_one() {
        // Quadrature assigns whole samples to bins: about 1e-5 of slack.
        let disk = Spherocylinder::from_alpha(1.0, 0.0).surface_by_polar_angle(36);
        assert!((disk.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(
            disk.iter().all(|x| (x - 1.0 / 36.0).abs() < 2e-5),
            "{disk:?}"
        );
        // A sphere: the share of a polar-angle band is half its width in cos(theta).
        let sphere = Ellipsoid::from_alpha(1.0, 0.0).surface_by_polar_angle(36);
        assert!((sphere.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        for (k, x) in sphere.iter().enumerate() {
            let (t0, t1) = (PI * k as f64 / 36.0, PI * (k + 1) as f64 / 36.0);
            assert!(
                (x - 0.5 * (t0.cos() - t1.cos())).abs() < 2e-5,
                "band {k}: {x}"
            );
        }
    }

    #[test]
    fn spherocylinder_flat_sides_hold_their_share_of_the_perimeter() {
        // alpha = 2, D = 1: flat sides of length 2 each, caps of total length pi. Seen from
        // the center, the upper flat side spans polar angles atan2(0.5, 1) .. pi - that.
        let s = Spherocylinder::from_alpha(1.0, 2.0);
        let bins = 3600;
        let w = s.surface_by_polar_angle(bins);
        let edge = 0.5f64.atan2(1.0);
        let inside = |k: usize| {
            let lo = std::f64::consts::TAU * k as f64 / bins as f64;
            let hi = std::f64::consts::TAU * (k + 1) as f64 / bins as f64;
            lo >= edge && hi <= PI - edge
        };
        let upper: f64 = (0..bins).filter(|&k| inside(k)).map(|k| w[k]).sum();
        let expected = 2.0 / (4.0 + PI);
        assert!((upper - expected).abs() < 2e-3, "{upper} vs {expected}");
    }

    #[test]
    fn ellipsoid_has_the_volume_of_its_sphere() {
        for alpha in [0.0, 0.2, 0.7] {
            let e = Ellipsoid::from_alpha(1.0, alpha);
            assert!((e.measure() - PI / 6.0).abs() < 1e-14);
            let b = e.semi_axes;
            assert!((b.x / b.y - (1.0 + alpha)).abs() < 1e-14);
        }
    }
}
