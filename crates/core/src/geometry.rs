//! The ground plane `Q` and small vector helpers.

use crate::error::{ConfigError, finite};
use serde::{Deserialize, Serialize};

/// A point or vector in the ground plane `(E, N)`.
pub type Vec2 = nalgebra::Vector2<f64>;
/// A point or vector in space `(E, N, h)`.
pub type Vec3 = nalgebra::Vector3<f64>;

/// The ground projection `(E, N)` of a point `(E, N, h)`.
#[inline]
pub fn ground(p: &Vec3) -> Vec2 {
    Vec2::new(p.x, p.y)
}

/// The rectangle `Q = [e_min, e_max] x [n_min, n_max]` of the ground plane.
///
/// The thesis does not state its size; the default `[0, 100] x [0, 100]` m
/// fits the cost magnitudes of its Figure 4.7 (DESIGN.md, "Area").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Area {
    /// Smallest East coordinate (m).
    pub e_min: f64,
    /// Largest East coordinate (m).
    pub e_max: f64,
    /// Smallest North coordinate (m).
    pub n_min: f64,
    /// Largest North coordinate (m).
    pub n_max: f64,
}

impl Default for Area {
    fn default() -> Self {
        Self { e_min: 0.0, e_max: 100.0, n_min: 0.0, n_max: 100.0 }
    }
}

impl Area {
    /// Checks that the bounds are finite and span a non-empty rectangle.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the bad bound.
    pub fn validate(&self) -> Result<(), ConfigError> {
        finite("e_min", self.e_min)?;
        finite("e_max", self.e_max)?;
        finite("n_min", self.n_min)?;
        finite("n_max", self.n_max)?;
        if self.e_max <= self.e_min {
            return Err(ConfigError::new("e_max", "must be greater than e_min"));
        }
        if self.n_max <= self.n_min {
            return Err(ConfigError::new("n_max", "must be greater than n_min"));
        }
        Ok(())
    }

    /// Width along East (m).
    pub fn width(&self) -> f64 {
        self.e_max - self.e_min
    }

    /// Height along North (m).
    pub fn height(&self) -> f64 {
        self.n_max - self.n_min
    }

    /// Area `|Q|` (m^2).
    pub fn measure(&self) -> f64 {
        self.width() * self.height()
    }

    /// Length of the diagonal (m), the natural length scale of `Q`.
    pub fn diameter(&self) -> f64 {
        self.width().hypot(self.height())
    }

    /// The centre of `Q`.
    pub fn centre(&self) -> Vec2 {
        Vec2::new(0.5 * (self.e_min + self.e_max), 0.5 * (self.n_min + self.n_max))
    }

    /// Whether `p` lies in the closed rectangle.
    pub fn contains(&self, p: &Vec2) -> bool {
        p.x >= self.e_min && p.x <= self.e_max && p.y >= self.n_min && p.y <= self.n_max
    }

    /// Reflects `p` at the borders until it lies in `Q` (mirror images;
    /// a point that would need more than a few reflections is clamped).
    pub fn reflect(&self, p: Vec2) -> Vec2 {
        Vec2::new(reflect_1d(p.x, self.e_min, self.e_max), reflect_1d(p.y, self.n_min, self.n_max))
    }
}

fn reflect_1d(mut x: f64, lo: f64, hi: f64) -> f64 {
    for _ in 0..4 {
        if x < lo {
            x = 2.0 * lo - x;
        } else if x > hi {
            x = 2.0 * hi - x;
        } else {
            return x;
        }
    }
    x.clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_stays_inside() {
        let q = Area::default();
        assert_eq!(q.reflect(Vec2::new(-1.0, 101.5)), Vec2::new(1.0, 98.5));
        assert_eq!(q.reflect(Vec2::new(50.0, 50.0)), Vec2::new(50.0, 50.0));
        let far = q.reflect(Vec2::new(-1e9, 1e9));
        assert!(q.contains(&far));
    }

    #[test]
    fn bad_area_names_field() {
        let q = Area { e_max: -1.0, ..Area::default() };
        assert_eq!(q.validate().unwrap_err().field, "e_max");
        let q = Area { n_min: f64::NAN, ..Area::default() };
        assert_eq!(q.validate().unwrap_err().field, "n_min");
    }
}
