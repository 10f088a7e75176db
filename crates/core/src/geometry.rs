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
    /// Largest magnitude of a bound (m), a million kilometres: squared
    /// distances across `Q` stay far from overflowing `f64`.
    pub const MAX_COORDINATE: f64 = 1e9;
    /// Smallest width and height (m): squared distances within `Q` stay far
    /// from underflowing, and the partition's tolerances (1e-12 of `Q`'s
    /// scale) from the subnormal range.
    pub const MIN_SIDE: f64 = 1e-3;
    /// Smallest width and height relative to the largest magnitude of a
    /// bound: the partition's tolerances are fractions of that magnitude
    /// (points closer than 1e-12 of it are one point, vertices within 1e-8
    /// of it are snapped, coincident agents are separated by ten times
    /// that), so they stay below a thousandth of `Q`'s side.
    pub const MIN_RELATIVE_SIDE: f64 = 1e-4;

    /// Checks that the bounds are finite, at most [`Area::MAX_COORDINATE`]
    /// in magnitude, and span a rectangle at least [`Area::MIN_SIDE`] wide
    /// and high, and at least [`Area::MIN_RELATIVE_SIDE`] of the largest
    /// bound's magnitude.
    ///
    /// # Errors
    /// A [`ConfigError`] naming the bad bound.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (field, v) in [("e_min", self.e_min), ("e_max", self.e_max), ("n_min", self.n_min), ("n_max", self.n_max)] {
            finite(field, v)?;
            if v.abs() > Self::MAX_COORDINATE {
                return Err(ConfigError::new(
                    field,
                    format!("must be at most {:e} m in magnitude, got {v}", Self::MAX_COORDINATE),
                ));
            }
        }
        if self.e_max <= self.e_min {
            return Err(ConfigError::new("e_max", "must be greater than e_min"));
        }
        if self.n_max <= self.n_min {
            return Err(ConfigError::new("n_max", "must be greater than n_min"));
        }
        let magnitude = self.magnitude();
        for (field, side) in [("e_max", self.width()), ("n_max", self.height())] {
            if side < Self::MIN_SIDE {
                return Err(ConfigError::new(
                    field,
                    format!("spans {side} m; Q must be at least {:e} m wide and high", Self::MIN_SIDE),
                ));
            }
            if side < Self::MIN_RELATIVE_SIDE * magnitude {
                return Err(ConfigError::new(
                    field,
                    format!(
                        "spans {side} m at coordinates of {magnitude:e} m: a side must be at least {:e} of the \
                         coordinates' magnitude (the partition's tolerances scale with it); move the origin \
                         closer to Q",
                        Self::MIN_RELATIVE_SIDE
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Largest magnitude of a bound (m).
    pub fn magnitude(&self) -> f64 {
        self.e_min.abs().max(self.e_max.abs()).max(self.n_min.abs()).max(self.n_max.abs())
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
        // squared distances of a Q of 1e-300 m underflow to 0 (the
        // partition's separation of coincident agents never ended); of
        // 1e300 m they overflow
        let q = Area { e_max: 1e-300, n_max: 1e-300, ..Area::default() };
        assert_eq!(q.validate().unwrap_err().field, "e_max");
        let q = Area { n_max: 1e-4, ..Area::default() };
        assert_eq!(q.validate().unwrap_err().field, "n_max");
        let q = Area { e_min: -1e300, ..Area::default() };
        assert_eq!(q.validate().unwrap_err().field, "e_min");
        // 10 m at 1e8 m from the origin: the tolerances would be metres
        let q = Area { e_min: 1e8, e_max: 1e8 + 10.0, n_min: 0.0, n_max: 10.0 };
        assert_eq!(q.validate().unwrap_err().field, "e_max");
        let utm = Area { e_min: 5e5, e_max: 5e5 + 1000.0, n_min: 5e6, n_max: 5e6 + 1000.0 };
        assert!(utm.validate().is_ok());
        assert_eq!(Area { n_max: 5e6 + 100.0, ..utm }.validate().unwrap_err().field, "n_max");
        let small = Area { e_max: Area::MIN_SIDE, n_max: Area::MIN_SIDE, ..Area::default() };
        assert!(small.validate().is_ok());
        let large = Area { e_min: -Area::MAX_COORDINATE, e_max: Area::MAX_COORDINATE, n_min: -1e5, n_max: 1e5 };
        assert!(large.validate().is_ok());
    }
}
