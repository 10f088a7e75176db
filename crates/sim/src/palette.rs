//! The colours every figure and the replay page share, as plain RGB so that
//! both the plotting back-end (feature `plots`) and the replay page
//! (feature `replay`) read them without depending on each other.

/// A qualitative palette (distinct hues, readable on white), as `(r, g, b)`.
pub const RGB: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// Colour `i` of [`RGB`] as `#rrggbb`, cycling.
pub fn hex(i: usize) -> String {
    let (r, g, b) = RGB[i % RGB.len()];
    format!("#{r:02x}{g:02x}{b:02x}")
}
