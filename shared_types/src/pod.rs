//! [`Pod`]: samples for which every byte pattern is a valid value, so a loan can be written
//! in place without zeroing it first ([`Publisher::publish_overwrite`](crate::Publisher::publish_overwrite)).
//!
//! A 64 KiB grid zeroed and then copied is written twice; overwritten, once. What a loan holds
//! before it is written is whatever its shared memory held (zeros from the operating system,
//! or an earlier sample of the same type), so the writer must write every field it sends.
//!
//! ```
//! use shared_types::{FloeNode, Namespace, OccupancyGrid};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let ns = Namespace::new(&format!("doc-pod-{}", std::process::id()))?;
//! let node = FloeNode::builder("floe-doc").namespace(ns).create()?;
//! let grids = node.publisher::<OccupancyGrid>()?;
//! let map = OccupancyGrid::new_boxed();
//! // every field written: the whole grid copied over the loan's old bytes
//! grids.publish_overwrite(|g| *g = *map)?;
//! assert_eq!(grids.sent(), 1);
//! # Ok(())
//! # }
//! ```

use crate::topics::TopicSample;

/// A sample type whose every byte pattern is a valid value.
///
/// # Safety
///
/// The type is `#[repr(C)]`, has no padding bytes, and holds only integers, floats and
/// arrays of them (no `bool`, `char`, enum, reference or pointer).
pub unsafe trait Pod: TopicSample {}

// SAFETY: a header (three u64), four f32 and 360 f32: 24 + 16 + 1440 = 1480 bytes, the size
// asserted in `scan`, so no padding; only integers and floats.
unsafe impl Pod for crate::LaserScan {}
// SAFETY: a header (three u64), width, height (u32), resolution (f32), `_pad` (u32), two f64
// and 65,536 i8 cells: 24 + 16 + 16 + 65536 = 65592 bytes, the size asserted in `grid`, so no
// padding; only integers and floats.
unsafe impl Pod for crate::OccupancyGrid {}
