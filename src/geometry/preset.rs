//! The preview presets of the contract (section 2): each one's shape, size,
//! floor height and description, decided here and nowhere else.

use super::{Cube, Cylinder, Shape, Sphere, Square, Torus};

/// The preview shapes of the contract (section 2), all centred at the origin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Preset {
    /// Radius 1.
    Sphere,
    /// Axis-aligned box [-0.8, 0.8]^3.
    Cube,
    /// Axis y, radius 0.8, y in [-1, 1], flat caps.
    Cylinder,
    /// Axis y, major radius 0.75, minor radius 0.25.
    Torus,
    /// Square x, y in [-1, 1] at z = 0, two-sided.
    Plane,
}

impl Preset {
    /// Every preset, in the order the contract lists them.
    pub const ALL: [Preset; 5] = [
        Preset::Sphere,
        Preset::Cube,
        Preset::Cylinder,
        Preset::Torus,
        Preset::Plane,
    ];

    /// The contract's name for the preset.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Sphere => "sphere",
            Preset::Cube => "cube",
            Preset::Cylinder => "cylinder",
            Preset::Torus => "torus",
            Preset::Plane => "plane",
        }
    }

    /// The shape at the contract's size.
    pub fn shape(self) -> Shape {
        match self {
            Preset::Sphere => Shape::Sphere(Sphere { radius: 1.0 }),
            Preset::Cube => Shape::Cube(Cube { half: 0.8 }),
            Preset::Cylinder => Shape::Cylinder(Cylinder {
                radius: 0.8,
                half_height: 1.0,
            }),
            Preset::Torus => Shape::Torus(Torus {
                major: 0.75,
                minor: 0.25,
            }),
            Preset::Plane => Shape::Square(Square { half: 1.0 }),
        }
    }

    /// Where the optional floor sits: the lowest y of the shape (world units),
    /// so the object rests on it.
    pub fn floor_height(self) -> f64 {
        self.shape().lowest_y()
    }

    /// The definition in words, from the same sizes the renderer uses.
    pub fn description(self) -> String {
        match self.shape() {
            Shape::Sphere(s) => format!("sphere of radius {}", s.radius),
            Shape::Cube(c) => format!("axis-aligned box [-{h}, {h}]^3", h = c.half),
            Shape::Cylinder(c) => format!(
                "cylinder, axis y, radius {}, y in [-{h}, {h}], flat caps",
                c.radius,
                h = c.half_height
            ),
            Shape::Torus(t) => format!(
                "torus, axis y, major radius {}, minor radius {}",
                t.major, t.minor
            ),
            Shape::Square(s) => {
                format!("square x, y in [-{h}, {h}] at z = 0, two-sided", h = s.half)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_heights_are_the_contracts() {
        // Contract section 2: -1 for sphere, cylinder and plane, -0.8 for the cube,
        // -0.25 for the torus.
        let heights = Preset::ALL.map(Preset::floor_height);
        assert_eq!(heights, [-1.0, -0.8, -1.0, -0.25, -1.0]);
    }

    #[test]
    fn descriptions_state_the_contracts_sizes() {
        assert_eq!(Preset::Sphere.description(), "sphere of radius 1");
        assert_eq!(Preset::Cube.description(), "axis-aligned box [-0.8, 0.8]^3");
        assert_eq!(
            Preset::Cylinder.description(),
            "cylinder, axis y, radius 0.8, y in [-1, 1], flat caps"
        );
        assert_eq!(
            Preset::Torus.description(),
            "torus, axis y, major radius 0.75, minor radius 0.25"
        );
        assert_eq!(
            Preset::Plane.description(),
            "square x, y in [-1, 1] at z = 0, two-sided"
        );
    }
}
