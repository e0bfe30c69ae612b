//! The people walking in the simulated world, as the simulator knows them: ground truth for
//! pictures and the live view, never an input of the robot's processes (the robot sees people
//! only in its scans).
//!
//! ```
//! use shared_types::{MAX_PEOPLE, People, Person};
//!
//! let mut p = People::default();
//! p.set(&[Person { x: 2.0, y: 1.0, radius: 0.25, speed: 0.8 }]);
//! assert_eq!((p.count, p.shown().len()), (1, 1));
//! assert!(MAX_PEOPLE >= 3, "a random world has up to three");
//! ```

use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};

use crate::header::Header;
#[cfg(feature = "wire")]
use crate::wire;

/// The people a [`People`] sample carries at most (a world with more lists the first ones).
pub const MAX_PEOPLE: usize = 16;

/// One person: a disc in the world frame.
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct Person {
    /// Centre x, metres (world frame).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub x: f32,
    /// Centre y, metres (world frame).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub y: f32,
    /// Radius, metres.
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub radius: f32,
    /// Walking speed, m/s (0 while standing).
    #[cfg_attr(feature = "wire", serde(with = "wire::float"), schemars(with = "Option<f32>"))]
    pub speed: f32,
}

/// The people in the world, on [`Topic::People`](crate::Topic::People) (simulator only).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend, PlacementDefault)]
#[type_name("floe::People::v1")]
#[cfg_attr(feature = "wire", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema))]
pub struct People {
    /// Common header.
    #[cfg_attr(feature = "wire", serde(alias = "floe_header"))]
    pub header: Header,
    /// People in the world (may exceed [`MAX_PEOPLE`]: then only the first are listed).
    pub count: u32,
    /// Padding (zero).
    pub _pad: u32,
    /// The first `min(count, MAX_PEOPLE)` people; the rest is zero.
    pub people: [Person; MAX_PEOPLE],
}

const _: () = assert!(size_of::<Person>() == 16 && align_of::<Person>() == 4);
const _: () = assert!(size_of::<People>() == 24 + 8 + 16 * MAX_PEOPLE && align_of::<People>() == 8);

impl People {
    /// Lists `people` (the first [`MAX_PEOPLE`] of them), zeroing the other slots.
    pub fn set(&mut self, people: &[Person]) {
        self.count = people.len().min(u32::MAX as usize) as u32;
        for (i, slot) in self.people.iter_mut().enumerate() {
            *slot = people.get(i).copied().unwrap_or_default();
        }
    }

    /// The people listed.
    pub fn shown(&self) -> &[Person] {
        &self.people[..(self.count as usize).min(MAX_PEOPLE)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn more_than_fit_are_counted_and_the_first_listed() {
        let many: Vec<Person> = (0..20)
            .map(|i| Person {
                x: i as f32,
                ..Person::default()
            })
            .collect();
        let mut p = People::default();
        p.set(&many);
        assert_eq!(p.count, 20);
        assert_eq!(p.shown().len(), MAX_PEOPLE);
        assert_eq!(p.shown()[15].x, 15.0);
        p.set(&many[..2]);
        assert_eq!((p.shown().len(), p.people[2]), (2, Person::default()));
    }
}
