//! Typed errors, one enum per stage, joined in [`enum@Error`].

use thiserror::Error;

use crate::lsystem::LsystemError;

/// Reading a scanned point cloud (`core::scan`) or tracing a tree in it.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScanError {
    /// The file holds no points.
    #[error("the scan holds no points")]
    Empty,
    /// A line of a text cloud is not three numbers (or is not text at all).
    #[error("line {line}: {message}")]
    Line {
        /// 1-based line.
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("point {point}: a coordinate is not a finite number")]
    NonFinite {
        /// 0-based point index.
        point: usize,
    },
    /// The PLY header is malformed or describes data this reader does not take.
    #[error("PLY header: {0}")]
    PlyHeader(String),
    /// The LAS header is malformed or describes data this reader does not take (LAZ,
    /// LASzip-compressed, among them).
    #[error("LAS header: {0}")]
    LasHeader(String),
    /// The file ends before the points its header announces.
    #[error("the file is truncated: {0}")]
    Truncated(String),
    /// More points than the budget allows.
    #[error("the scan has {count} points or more, over this build's budget of {limit}")]
    TooManyPoints {
        /// Points found (at least).
        count: usize,
        /// The budget.
        limit: usize,
    },
    /// Coordinates so large that the cloud cannot be placed in single precision.
    #[error("the scan spans {extent} m, over the {limit} m a tree can span")]
    TooLarge {
        /// The largest extent of the bounding box, metres.
        extent: f64,
        /// The limit.
        limit: f64,
    },
    /// No tree could be traced.
    #[error("no tree found in the scan: {0}")]
    NoTree(String),
    /// More trace strokes than a document may hold.
    #[error("the document has {count} trace strokes, over the {limit} a trace joins")]
    TooManyStrokes {
        /// Trace strokes found.
        count: usize,
        /// The limit.
        limit: usize,
    },
}

/// Reading or validating a document.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum DocumentError {
    /// The text is not valid JSON or does not fit the document's shape.
    #[error("malformed document at line {line}, column {column}: {message}")]
    Json {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser expected.
        message: String,
    },
    /// A `NaN` or `Infinity` literal, which JSON does not allow.
    #[error(
        "non-finite number `{literal}` at line {line}, column {column}: coordinates must be finite numbers"
    )]
    NonFiniteLiteral {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The literal found.
        literal: String,
    },
    /// The `format` field names another format.
    #[error("not a treesketch document (format is \"{found}\")")]
    WrongFormat {
        /// The format found.
        found: String,
    },
    /// The document was written by a newer treesketch.
    #[error("document version {found} is not supported: this build reads versions 1 to {supported}")]
    UnsupportedVersion {
        /// The version found.
        found: u32,
        /// The newest version this build reads.
        supported: u32,
    },
    /// The canvas size is not a positive finite size.
    #[error("canvas size {width}×{height} is invalid: both must be finite and at least 1")]
    InvalidCanvas {
        /// Width found.
        width: f32,
        /// Height found.
        height: f32,
    },
    /// A stroke point is NaN or infinite (for example a number too large for f32).
    #[error("stroke {stroke}, point {point}: coordinate is not a finite number")]
    NonFinitePoint {
        /// Stroke index.
        stroke: usize,
        /// Point index.
        point: usize,
    },
    /// The pressure array does not match the points.
    #[error("stroke {stroke}: {pressure} pressure values for {points} points")]
    PressureLength {
        /// Stroke index.
        stroke: usize,
        /// Pressure values found.
        pressure: usize,
        /// Points in the stroke.
        points: usize,
    },
    /// A pressure value outside `[0, 1]` or not finite.
    #[error("stroke {stroke}, point {point}: pressure must be a finite number in [0, 1]")]
    InvalidPressure {
        /// Stroke index.
        stroke: usize,
        /// Point index.
        point: usize,
    },
    /// The tilt array does not match the points.
    #[error("stroke {stroke}: {tilt} tilt values for {points} points")]
    TiltLength {
        /// Stroke index.
        stroke: usize,
        /// Tilt values found.
        tilt: usize,
        /// Points in the stroke.
        points: usize,
    },
    /// A tilt angle outside `[-90, 90]` degrees or not finite.
    #[error("stroke {stroke}, point {point}: tilt must be two finite angles in [-90, 90] degrees")]
    InvalidTilt {
        /// Stroke index.
        stroke: usize,
        /// Point index.
        point: usize,
    },
    /// A camera has a non-finite or out-of-range field.
    #[error("{}: camera has a non-finite or out-of-range field", match stroke { Some(s) => format!("stroke {s}"), None => "document".to_owned() })]
    InvalidCamera {
        /// The stroke whose camera is wrong, `None` for the document camera.
        stroke: Option<usize>,
    },
    /// A setting out of range.
    #[error("setting {name} = {value} is out of range [{min}, {max}]")]
    InvalidSetting {
        /// Setting name.
        name: &'static str,
        /// Value found.
        value: f64,
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
    },
    /// More strokes than [`crate::document::MAX_STROKES`].
    #[error("document has {count} strokes; the limit is {limit}")]
    TooManyStrokes {
        /// Strokes found.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// A brush stroke's rules text is longer than [`crate::document::MAX_RULES_BYTES`].
    #[error("stroke {stroke}: L-system rules are {bytes} bytes; the limit is {limit}")]
    RulesTooLong {
        /// Stroke index.
        stroke: usize,
        /// Bytes found.
        bytes: usize,
        /// The limit.
        limit: usize,
    },
    /// A brush parameter is not a finite number.
    #[error("stroke {stroke}: parameter `{name}` is not a finite number")]
    InvalidParam {
        /// Stroke index.
        stroke: usize,
        /// Parameter name.
        name: String,
    },
    /// More operations than [`crate::document::MAX_OPERATIONS`].
    #[error("document has {count} operations; the limit is {limit}")]
    TooManyOperations {
        /// Operations found.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// An operation refers to a stroke that is not a branch, or has a bad parameter.
    #[error("operation {operation}: {reason}")]
    InvalidOperation {
        /// Operation index.
        operation: usize,
        /// What is wrong.
        reason: String,
    },
    /// More points than [`crate::document::MAX_TOTAL_POINTS`].
    #[error("document has {count} points; the limit is {limit}")]
    TooManyPoints {
        /// Points found.
        count: usize,
        /// The limit.
        limit: usize,
    },
}

/// Lifting strokes to 3D.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum LiftError {
    /// The document has no strokes.
    #[error("document has no strokes: nothing to build")]
    NoStrokes,
    /// Every stroke was too short to become a branch.
    #[error("none of the {strokes} strokes has two distinct points: nothing to build")]
    NothingUsable {
        /// Strokes in the document.
        strokes: usize,
    },
    /// A stroke's camera (its own or the document's) has a non-finite or out-of-range field.
    #[error("stroke {stroke}: its camera has a non-finite or out-of-range field")]
    InvalidCamera {
        /// Stroke index.
        stroke: usize,
    },
    /// A stroke's camera cannot see its points (e.g. a degenerate camera).
    #[error("stroke {stroke}: its points cannot be lifted under its camera")]
    Unprojectable {
        /// Stroke index.
        stroke: usize,
    },
}

/// Growing brush strokes and applying operations.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum GrowError {
    /// A brush stroke names a preset that does not exist.
    #[error("stroke {stroke}: no L-system preset is called \"{name}\" (presets: {known})")]
    UnknownPreset {
        /// Stroke index.
        stroke: usize,
        /// The name given.
        name: String,
        /// The presets there are.
        known: String,
    },
    /// A brush stroke's rules do not parse, derive or interpret.
    #[error("stroke {stroke}: {error}")]
    Rules {
        /// Stroke index.
        stroke: usize,
        /// What the L-system engine reported (with line and column for parse errors).
        error: LsystemError,
    },
    /// A brush parameter is out of range.
    #[error("stroke {stroke}: brush parameter {name} = {value} is out of range")]
    BadParam {
        /// Stroke index.
        stroke: usize,
        /// Parameter name.
        name: &'static str,
        /// Value found.
        value: f64,
    },
    /// A brush stroke would grow more branches than allowed.
    #[error("stroke {stroke}: the L-system grows {count} branches; the limit is {limit}")]
    TooManyBranches {
        /// Stroke index.
        stroke: usize,
        /// Branches it would grow.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// The tree grows more branches than the build's [`Budget`](crate::pipeline::Budget)
    /// holds.
    #[error(
        "{what} gives the tree {count} branches, over this build's budget of {limit}: \
         shorten the L-system strokes or lower their steps, or lower the twigs' density or levels"
    )]
    OverBudget {
        /// What grew them: a stroke ("stroke 3"), the operations or the twigs.
        what: String,
        /// Branches the tree has then.
        count: usize,
        /// The budget.
        limit: usize,
    },
    /// The brush strokes up to `stroke` grow shoots that certainly carry more leaves
    /// than a mesh within the build's [`Budget`](crate::pipeline::Budget) holds
    /// ([`LeafRoom`](crate::grow::LeafRoom)).
    #[error(
        "stroke {stroke}: the L-system strokes up to this one grow shoots with at least {leaves} leaves, \
         over the {limit} a mesh within this build's budget holds: lower leaves.density, \
         or shorten the L-system strokes or lower their steps"
    )]
    TooManyLeaves {
        /// The stroke at which the count passed the bound.
        stroke: usize,
        /// Leaves counted so far, at least.
        leaves: usize,
        /// Most leaves the mesh holds.
        limit: usize,
    },
    /// A brush stroke's L-system draws nothing to grow along.
    #[error("stroke {stroke}: the L-system draws no branch (it needs an F)")]
    NothingGrown {
        /// Stroke index.
        stroke: usize,
    },
    /// The twig settings would grow more twigs than allowed.
    #[error(
        "twigs: the settings would grow about {count} twigs; the limit is {limit} (lower twigs.density or twigs.orders)"
    )]
    TooManyTwigs {
        /// Estimated twig count.
        count: usize,
        /// The limit.
        limit: usize,
    },
    /// An operation cannot be applied.
    #[error("operation {operation}: {reason}")]
    Operation {
        /// Operation index.
        operation: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Meshing a skeleton.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MeshError {
    /// A skeleton point or radius is NaN or infinite.
    #[error("branch {branch}: point or radius is not finite")]
    NonFinite {
        /// Branch index.
        branch: usize,
    },
    /// The mesh would exceed 32-bit indices.
    #[error(
        "mesh would have {vertices} vertices, over the limit of {limit}: lower the detail, \
         the leaf density or the twigs"
    )]
    TooLarge {
        /// Vertices needed (at least).
        vertices: usize,
        /// The limit.
        limit: usize,
    },
    /// Branch `branch` would carry the leaves past the mesh's limit.
    #[error(
        "branch {branch} would take the leaves past {limit}, the most a mesh holds (lower leaves.density, or draw shorter strokes)"
    )]
    TooManyLeaves {
        /// The branch whose leaves went over.
        branch: usize,
        /// Most leaves a mesh holds.
        limit: usize,
    },
}

/// Writing glTF.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ExportError {
    /// The mesh has no triangles.
    #[error("the mesh is empty: nothing to export")]
    EmptyMesh,
    /// The binary chunk would exceed what a .glb can hold.
    #[error("the mesh needs {bytes} bytes, over the .glb limit")]
    TooLarge {
        /// Bytes needed.
        bytes: usize,
    },
    /// Serialising the glTF JSON failed.
    #[error("could not write glTF JSON: {0}")]
    Json(String),
    /// Encoding a texture as PNG failed.
    #[error("could not encode a texture as PNG: {0}")]
    Png(String),
    /// The vertex attribute arrays differ in length.
    #[error("mesh has {positions} positions but {normals} normals and {uvs} uvs")]
    AttributeLengths {
        /// Positions.
        positions: usize,
        /// Normals.
        normals: usize,
        /// UVs.
        uvs: usize,
    },
    /// A mesh part's vertex data holds a NaN or an infinity, or its positions span more
    /// than `f32` can hold (quantized export).
    #[error("mesh part {part}: a position, normal, tangent or texture coordinate is not finite")]
    NonFinite {
        /// The part's name.
        part: String,
    },
    /// A mesh part's index lies outside the part's vertex range.
    #[error("mesh part {part}: index {index} lies outside its vertex range")]
    IndexOutsidePart {
        /// The part's name.
        part: String,
        /// The offending index.
        index: u32,
    },
    /// Writing out the leaves of a mesh that only lists them failed (a mesh built for a
    /// renderer that draws them as instances: see `Mesh::leaves_unwritten`).
    #[error("could not write out the leaves: {0}")]
    Leaves(MeshError),
    /// Instanced export of a mesh whose leaf part does not match its leaf instances.
    #[error("{instances} leaf instances do not describe a leaf part of {vertices} vertices")]
    LeafInstances {
        /// Leaf instances in the mesh.
        instances: usize,
        /// Vertices of its leaf part.
        vertices: usize,
    },
}

/// Any error of the pipeline.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// Reading the document.
    #[error(transparent)]
    Document(#[from] DocumentError),
    /// Lifting.
    #[error(transparent)]
    Lift(#[from] LiftError),
    /// Growing.
    #[error(transparent)]
    Grow(#[from] GrowError),
    /// Meshing.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// Exporting.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// Reading or tracing a scanned point cloud.
    #[error(transparent)]
    Scan(#[from] ScanError),
}

/// Errors of share links (`crate::share`).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ShareError {
    /// The drawing's link would be too long.
    #[error(
        "the drawing is too large for a link ({chars} characters, the most is {limit}): download the document instead"
    )]
    TooLarge {
        /// Characters the fragment has or would have.
        chars: usize,
        /// The most a fragment may have.
        limit: usize,
    },
    /// The fragment does not start with `doc=`.
    #[error("this link carries no drawing (its fragment does not start with \"doc=\")")]
    NotALink,
    /// A character outside base64url.
    #[error("the link is damaged: character {at} of its drawing is not base64url")]
    BadCharacter {
        /// Index in the encoded drawing.
        at: usize,
    },
    /// The compressed data does not inflate.
    #[error("the link is damaged: its drawing does not decompress ({0})")]
    Corrupt(String),
    /// The data inflates to more than a document may be.
    #[error("the link's drawing decompresses to more than {limit} bytes")]
    InflatesTooLarge {
        /// The most bytes allowed.
        limit: usize,
    },
    /// The document could not be written as JSON.
    #[error("the drawing could not be written: {0}")]
    Json(String),
    /// The inflated text is not a valid document.
    #[error("the link's drawing is not a valid document: {0}")]
    Document(DocumentError),
}
