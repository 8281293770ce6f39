//! Errors returned while making rays and building or loading grids.
//!
//! Traversal itself never fails: every value that could make it misbehave is
//! rejected here, when the ray or the grid is made.

use core::fmt;

/// Why a ray, a primitive or a grid could not be made.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum GridError {
    /// A ray origin component is NaN or infinite.
    NonFiniteOrigin {
        /// The offending origin.
        origin: [f32; 3],
    },
    /// A ray direction is zero, NaN or infinite.
    BadDirection {
        /// The offending direction.
        direction: [f32; 3],
    },
    /// `tmin` or `tmax` is NaN, or `tmin` is negative infinity.
    BadInterval {
        /// The ray's tmin.
        tmin: f32,
        /// The ray's tmax.
        tmax: f32,
    },
    /// A vertex coordinate is NaN or infinite.
    NonFiniteVertex {
        /// Index of the primitive in its list (triangles or polygons).
        primitive: usize,
        /// The offending vertex.
        vertex: [f32; 3],
    },
    /// A polygon has fewer than three vertices.
    TooFewVertices {
        /// Index of the polygon.
        polygon: usize,
        /// How many vertices it has.
        count: usize,
    },
    /// A polygon has zero area, so it has no plane.
    DegeneratePolygon {
        /// Index of the polygon.
        polygon: usize,
    },
    /// A polygon's vertices do not lie in one plane.
    NonPlanarPolygon {
        /// Index of the polygon.
        polygon: usize,
        /// Largest distance of a vertex from the fitted plane, relative to the polygon's size.
        deviation: f32,
    },
    /// The grid box is empty, inverted or not finite.
    BadBounds {
        /// Box minimum.
        min: [f32; 3],
        /// Box maximum.
        max: [f32; 3],
    },
    /// The resolution has a zero axis or exceeds the supported maximum.
    BadResolution {
        /// Requested resolution.
        resolution: [u32; 3],
    },
    /// Too many primitives or references for 32-bit indices.
    TooLarge {
        /// What overflowed.
        what: &'static str,
        /// The count that was asked for.
        count: u64,
    },
    /// A voxel list is malformed (unsorted cells, bad offsets, ids out of range).
    BadVoxelLists {
        /// What is wrong.
        reason: &'static str,
        /// The index (cell, offset or reference) at which it was found.
        at: u64,
    },
    /// A primitive is listed in a voxel it does not overlap, or missing from one it does.
    ListMismatch {
        /// The primitive id.
        primitive: u32,
        /// The voxel, as (i, j, k).
        voxel: [u32; 3],
        /// True when listed but not overlapping; false when overlapping but not listed.
        listed: bool,
    },
    /// Serialised bytes are malformed.
    BadBytes {
        /// What is wrong.
        reason: &'static str,
        /// Byte offset at which it was found.
        offset: usize,
    },
    /// A primitive reaches outside the grid's box (a grid traces nothing
    /// outside its box, so such a primitive would be missed where it pokes out).
    OutsideBox {
        /// Stored primitive number (triangles first, then polygons).
        primitive: usize,
        /// The vertex outside.
        vertex: [f32; 3],
    },
    /// The caller's primitive numbers are not one per primitive.
    BadIds {
        /// Primitives in the grid.
        expected: usize,
        /// Numbers given.
        got: usize,
    },
    /// Building or loading would need more memory than allowed.
    OverBudget {
        /// Bytes needed.
        needed: u64,
        /// Bytes allowed.
        limit: u64,
    },
}

impl fmt::Display for GridError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFiniteOrigin { origin } => {
                write!(f, "ray origin {origin:?} is not finite")
            }
            Self::BadDirection { direction } => {
                write!(f, "ray direction {direction:?} is zero or not finite")
            }
            Self::BadInterval { tmin, tmax } => {
                write!(f, "ray interval [{tmin}, {tmax}] is not valid")
            }
            Self::NonFiniteVertex { primitive, vertex } => {
                write!(
                    f,
                    "primitive {primitive} has a non-finite vertex {vertex:?}"
                )
            }
            Self::TooFewVertices { polygon, count } => {
                write!(
                    f,
                    "polygon {polygon} has {count} vertices; at least 3 are needed"
                )
            }
            Self::DegeneratePolygon { polygon } => write!(f, "polygon {polygon} has zero area"),
            Self::NonPlanarPolygon { polygon, deviation } => write!(
                f,
                "polygon {polygon} is not planar (a vertex lies {deviation} of its size off the plane)"
            ),
            Self::BadBounds { min, max } => {
                write!(f, "grid bounds {min:?}..{max:?} are empty or not finite")
            }
            Self::BadResolution { resolution } => {
                write!(f, "grid resolution {resolution:?} is zero or too large")
            }
            Self::TooLarge { what, count } => {
                write!(f, "{count} {what} exceed the 32-bit index range")
            }
            Self::BadVoxelLists { reason, at } => {
                write!(f, "voxel lists are malformed at {at}: {reason}")
            }
            Self::ListMismatch {
                primitive,
                voxel,
                listed,
            } => {
                if *listed {
                    write!(
                        f,
                        "primitive {primitive} is listed in voxel {voxel:?} but does not overlap it"
                    )
                } else {
                    write!(
                        f,
                        "primitive {primitive} overlaps voxel {voxel:?} but is not listed there"
                    )
                }
            }
            Self::BadBytes { reason, offset } => {
                write!(f, "serialised grid is malformed at byte {offset}: {reason}")
            }
            Self::OutsideBox { primitive, vertex } => write!(
                f,
                "primitive {primitive} has a vertex {vertex:?} outside the grid's box"
            ),
            Self::BadIds { expected, got } => {
                write!(f, "{got} primitive numbers given for {expected} primitives")
            }
            Self::OverBudget { needed, limit } => write!(
                f,
                "grid needs {needed} bytes, more than the limit of {limit} bytes"
            ),
        }
    }
}

impl core::error::Error for GridError {}
