//! [`Pod`]: samples for which every byte pattern is a valid value. Every floe sample type is
//! one ([`TopicSample`](crate::TopicSample) requires it), which gives them a byte form:
//!
//! - a loan can be written in place without zeroing it first
//!   ([`Publisher::publish_overwrite`](crate::Publisher::publish_overwrite)): a 64 KiB grid
//!   zeroed and then copied is written twice, overwritten once. What a loan holds before it
//!   is written is whatever its shared memory held (zeros from the operating system, or an
//!   earlier sample of the same type), so the writer must write every field it sends;
//! - a sample's bytes ([`Pod::as_bytes`]) are its wire form: the `#[repr(C)]` layout on a
//!   little-endian host, which is what the Zenoh bridge sends, and [`Pod::from_bytes`] reads
//!   them back (exact size, any content: checking values is the reader's job).
//!
//! ```
//! use shared_types::{FloeNode, Goal, Header, Namespace, OccupancyGrid, Pod};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-pod-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let grids = node.publisher::<OccupancyGrid>()?;
//! let map = OccupancyGrid::new_boxed();
//! // every field written: the whole grid copied over the loan's old bytes
//! grids.publish_overwrite(|g| *g = *map)?;
//! assert_eq!(grids.sent(), 1);
//!
//! let goal = Goal::at(Header::at(7), 1.5, -2.0);
//! assert_eq!(goal.as_bytes().len(), 40);
//! assert_eq!(Goal::from_bytes(goal.as_bytes()), Some(goal));
//! assert_eq!(Goal::from_bytes(&[0; 39]), None);
//! # Ok(())
//! # }
//! ```

/// A type whose every byte pattern is a valid value.
///
/// # Safety
///
/// The type is `#[repr(C)]`, has no padding bytes, and holds only integers, floats and
/// arrays of them (no `bool`, `char`, enum, reference or pointer).
pub unsafe trait Pod: Copy + 'static {
    /// The value's bytes, in memory order.
    fn as_bytes(&self) -> &[u8] {
        // SAFETY: `Self` has no padding (the trait's contract), so all `size_of::<Self>()`
        // bytes behind `self` are initialised; the slice borrows `self`.
        unsafe {
            core::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>())
        }
    }

    /// The value's bytes, writable: whatever is written is a valid value.
    fn as_bytes_mut(&mut self) -> &mut [u8] {
        // SAFETY: as in `as_bytes`, and every byte pattern is a valid `Self` (the trait's
        // contract), so no write through the slice can make `self` invalid.
        unsafe {
            core::slice::from_raw_parts_mut((self as *mut Self).cast::<u8>(), size_of::<Self>())
        }
    }

    /// The value whose bytes are `bytes`, if there are exactly `size_of::<Self>()` of them.
    fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != size_of::<Self>() {
            return None;
        }
        // SAFETY: `bytes` holds exactly one `Self`'s worth of initialised bytes and every
        // byte pattern is a valid `Self`; `read_unaligned` needs no alignment.
        Some(unsafe { core::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }
}

// SAFETY (all of the below): each is `#[repr(C)]` of a header (three u64) and integers,
// floats and arrays of them, ordered so that no padding is needed (explicit `_pad` fields
// where a u32 would leave a hole); its size is asserted equal to the sum of its fields next
// to its definition.
unsafe impl Pod for crate::Header {}
// 24 + four f32 + 360 f32 = 1480 bytes.
unsafe impl Pod for crate::LaserScan {}
// 24 + two i64 + u64 + f32 + u32 = 56 bytes.
unsafe impl Pod for crate::WheelTicks {}
// 24 + two f32 + two u32 = 40 bytes.
unsafe impl Pod for crate::WheelCommand {}
// 24 + two u32 = 32 bytes.
unsafe impl Pod for crate::EStop {}
// 24 + five f64 = 64 bytes.
unsafe impl Pod for crate::Pose2D {}
// 24 + two f64 = 40 bytes.
unsafe impl Pod for crate::Goal {}
// 24 + two u32 + u64 + seven f64 = 96 bytes.
unsafe impl Pod for crate::EpisodeStatus {}
// 24 + two u32, f32, u32, two f64, 65,536 i8 = 65,592 bytes.
unsafe impl Pod for crate::OccupancyGrid {}
// 24 + 2 x five f32 = 64 bytes.
unsafe impl Pod for crate::TrajectoryOccupancy {}
// 24 + two u32 + four f32 + five f32 + u32 = 64 bytes.
unsafe impl Pod for crate::Action {}
// four f32 = 16 bytes.
unsafe impl Pod for crate::Person {}
// 24 + two u32 + 16 people of 16 bytes.
unsafe impl Pod for crate::People {}
