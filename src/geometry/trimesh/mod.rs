//! Triangle surfaces from segmentations: reading (STL, legacy VTK POLYDATA,
//! OBJ), validation and the repairs a user expects, and ray casting.
//!
//! ```text
//! bytes ──read──▶ RawSurface (triangles as written, their lines)
//!       ──check──▶ CheckedSurface (one closed, manifold, consistently
//!                  oriented, outward-facing shell; repairs listed)
//!       ──Bvh──▶ ray casts along rays from the joint centre
//! ```
//!
//! Every refusal is a [`SurfaceError`] that names the file and the first
//! bad triangle or edge (triangles are numbered from 1 in file order; an
//! ASCII STL or OBJ triangle also gives its line). Coordinates are in the
//! file's own units until the caller scales them.

pub mod bvh;
pub mod check;
pub mod read;
pub mod sheet;

use thiserror::Error;

/// A triangle surface: vertex coordinates and triangles as vertex indices
/// (counter-clockwise seen from outside for a checked surface).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriMesh {
    /// Vertex coordinates.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles, indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// The surface formats arthro reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Format {
    /// ASCII STL (`solid … endsolid`).
    StlAscii,
    /// Binary STL (80-byte header, little-endian float32 triangles).
    StlBinary,
    /// Legacy VTK POLYDATA, ASCII or binary (`# vtk DataFile Version …`).
    VtkLegacy,
    /// Wavefront OBJ (`v` and `f` records; polygons are fanned).
    Obj,
}

impl Format {
    /// Name used in messages.
    pub fn name(self) -> &'static str {
        match self {
            Format::StlAscii => "ASCII STL",
            Format::StlBinary => "binary STL",
            Format::VtkLegacy => "legacy VTK",
            Format::Obj => "OBJ",
        }
    }
}

/// A surface as read from its file, before validation.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSurface {
    /// The file's name as the user wrote it (for messages).
    pub file: String,
    /// The format it was read as.
    pub format: Format,
    /// The triangles as written (STL: one vertex per corner, shared ones
    /// merged by exact coordinates, as the format intends).
    pub mesh: TriMesh,
    /// The 1-based line of each triangle, for ASCII STL and OBJ.
    pub lines: Option<Vec<usize>>,
}

impl RawSurface {
    /// How a message names triangle `t` (0-based): `triangle 17 (line 113)`.
    pub fn triangle_name(&self, t: usize) -> String {
        match self.lines.as_ref().and_then(|l| l.get(t)) {
            Some(line) => format!("triangle {} (line {line})", t + 1),
            None => format!("triangle {}", t + 1),
        }
    }
}

/// A repair made while checking a surface (always reported, never silent).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Repair {
    /// Vertices with identical coordinates were merged into one.
    MergedDuplicateVertices {
        /// How many vertices were removed.
        count: usize,
    },
    /// Vertices that no triangle uses were dropped.
    DroppedUnusedVertices {
        /// How many.
        count: usize,
    },
    /// The shell was inside out (its normals pointed inwards): every
    /// triangle was reversed.
    Reoriented,
}

impl std::fmt::Display for Repair {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Repair::MergedDuplicateVertices { count } => {
                write!(f, "merged {count} duplicate vertices")
            }
            Repair::DroppedUnusedVertices { count } => {
                write!(f, "dropped {count} vertices no triangle uses")
            }
            Repair::Reoriented => write!(
                f,
                "reversed every triangle (the surface was inside out: its normals pointed inwards)"
            ),
        }
    }
}

/// `1 edge`, `3 edges`.
pub(crate) fn count_of(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

/// A point for messages, 3 decimals.
pub(crate) fn fmt_point(p: [f64; 3]) -> String {
    format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
}

/// Why a surface file was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SurfaceError {
    /// The file could not be read.
    #[error("surface `{file}`: cannot read it: {message}")]
    Io {
        /// File.
        file: String,
        /// The system's message.
        message: String,
    },
    /// The file is larger than arthro reads.
    #[error("surface `{file}`: {bytes} bytes is more than the {limit} bytes arthro reads")]
    TooLarge {
        /// File.
        file: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// The extension names no format arthro reads.
    #[error(
        "surface `{file}`: unknown surface format `{extension}` (arthro reads .stl, .vtk and .obj)"
    )]
    UnknownFormat {
        /// File.
        file: String,
        /// Its extension.
        extension: String,
    },
    /// The bytes do not parse as the format.
    #[error("surface `{file}`: not a valid {format}{at}: {message}", format = format.name())]
    Parse {
        /// File.
        file: String,
        /// The format it was read as.
        format: Format,
        /// Where, if known (` at line 5`, ` in the facet starting at line 2`).
        at: String,
        /// What is wrong.
        message: String,
    },
    /// A binary STL whose triangle count does not match its length.
    #[error(
        "surface `{file}`: binary STL header claims {claimed} triangles ({expected} bytes) but the file has {actual} bytes (truncated, or not an STL)"
    )]
    StlLength {
        /// File.
        file: String,
        /// Triangle count in the header.
        claimed: u64,
        /// Bytes that count needs.
        expected: u64,
        /// Bytes the file has.
        actual: u64,
    },
    /// More triangles than arthro accepts.
    #[error(
        "surface `{file}`: at least {count} triangles, more than the {limit} arthro accepts (decimate the surface first)"
    )]
    TooManyTriangles {
        /// File.
        file: String,
        /// Triangles found or claimed.
        count: u64,
        /// The limit.
        limit: u64,
    },
    /// No triangles at all.
    #[error("surface `{file}`: has no triangles")]
    Empty {
        /// File.
        file: String,
    },
    /// A vertex with NaN or infinite coordinates.
    #[error("surface `{file}`: vertex {vertex} has a non-finite coordinate")]
    NonFinite {
        /// File.
        file: String,
        /// 1-based vertex.
        vertex: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "surface `{file}`: {triangle} refers to vertex {vertex}, but there are {count} vertices"
    )]
    BadIndex {
        /// File.
        file: String,
        /// Which triangle (named).
        triangle: String,
        /// The 1-based vertex it names.
        vertex: u64,
        /// Vertices in the file.
        count: usize,
    },
    /// A triangle with zero area (repeated or collinear corners).
    #[error("surface `{file}`: degenerate {triangle}: corners {corners} enclose no area ({n} in all); remove them in your mesh tool", n = count_of(*count, "degenerate triangle"))]
    Degenerate {
        /// File.
        file: String,
        /// Which triangle (named).
        triangle: String,
        /// Its corners.
        corners: String,
        /// How many triangles are degenerate.
        count: usize,
    },
    /// An edge shared by more than two triangles.
    #[error("surface `{file}`: non-manifold edge {edge}: {uses} triangles share it ({triangles}); {n} in all; a cartilage surface must be a single sheet at every edge", n = count_of(*count, "non-manifold edge"))]
    NonManifoldEdge {
        /// File.
        file: String,
        /// The edge, `(…)–(…)`.
        edge: String,
        /// Triangles using it.
        uses: usize,
        /// The triangles, named.
        triangles: String,
        /// Non-manifold edges in the surface.
        count: usize,
    },
    /// An edge used by only one triangle: the surface has a hole.
    #[error("surface `{file}`: not closed: edge {edge} of {triangle} borders a hole ({n} in all); export the segmentation as a closed surface", n = count_of(*count, "open edge"))]
    Open {
        /// File.
        file: String,
        /// Which triangle (named).
        triangle: String,
        /// The edge, `(…)–(…)`.
        edge: String,
        /// Open edges in the surface.
        count: usize,
    },
    /// Two neighbouring triangles run their shared edge the same way.
    #[error("surface `{file}`: inconsistent orientation: {first} and {second} both run edge {edge} the same way (one of them faces inwards); {n} run the same way", n = count_of(*count, "edge"))]
    Orientation {
        /// File.
        file: String,
        /// Triangles (named).
        first: String,
        /// Triangles (named).
        second: String,
        /// The edge, `(…)–(…)`.
        edge: String,
        /// Inconsistent edges.
        count: usize,
    },
    /// A vertex where two sheets touch (its triangles form more than one fan).
    #[error(
        "surface `{file}`: non-manifold vertex {at}: its triangles form {fans} separate fans (two sheets touch there)"
    )]
    NonManifoldVertex {
        /// File.
        file: String,
        /// Where.
        at: String,
        /// Fans found.
        fans: usize,
    },
    /// More than one closed shell in one file.
    #[error(
        "surface `{file}`: {shells} separate closed surfaces (of {sizes} triangles); one cartilage layer per file"
    )]
    Shells {
        /// File.
        file: String,
        /// How many.
        shells: usize,
        /// Their triangle counts.
        sizes: String,
    },
    /// Two triangles that share no corner cross each other.
    #[error("surface `{file}`: self-intersecting: {first} and {second} cross at {at}")]
    SelfIntersection {
        /// File.
        file: String,
        /// Triangles (named).
        first: String,
        /// Triangles (named).
        second: String,
        /// Where an edge of one crosses the other.
        at: String,
    },
}
