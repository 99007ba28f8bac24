//! Errors of the three stages: parsing, derivation and interpretation.
//!
//! Every parse error names the line and column (both 1-based, columns counted in
//! characters) and says what was expected, e.g. `4:9: expected ')' to close the
//! parameters of G`. Derivation errors name the limit that was hit and the step reached.

use thiserror::Error;

/// An error in the text of an L-system.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ParseError {
    /// Something other than what the grammar allows at this place.
    #[error("{line}:{column}: expected {expected}, found {found}")]
    Expected {
        /// Line, 1-based.
        line: usize,
        /// Column in characters, 1-based.
        column: usize,
        /// What the grammar allows here.
        expected: String,
        /// What the text has instead.
        found: String,
    },
    /// A name in an expression that is neither a parameter nor a constant.
    #[error(
        "{line}:{column}: unknown name '{name}' (not a parameter of this production, a #define or a function)"
    )]
    UnknownName {
        /// Line, 1-based.
        line: usize,
        /// Column in characters, 1-based.
        column: usize,
        /// The name.
        name: String,
    },
    /// A function called with the wrong number of arguments.
    #[error("{line}:{column}: {name} takes {expected} argument(s), found {found}")]
    Arity {
        /// Line, 1-based.
        line: usize,
        /// Column in characters, 1-based.
        column: usize,
        /// The function.
        name: String,
        /// Accepted argument counts, in words.
        expected: String,
        /// Arguments given.
        found: usize,
    },
    /// A statement that is well formed but not acceptable (bad value, duplicate, …).
    #[error("{line}:{column}: {message}")]
    Invalid {
        /// Line, 1-based.
        line: usize,
        /// Column in characters, 1-based.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// A `/*` comment that is never closed.
    #[error("{line}:{column}: comment '/*' is never closed with '*/'")]
    UnterminatedComment {
        /// Line, 1-based.
        line: usize,
        /// Column in characters, 1-based.
        column: usize,
    },
    /// Parentheses or operators nested deeper than the parser allows.
    #[error("{line}:{column}: expression nested deeper than {limit} levels")]
    TooDeep {
        /// Line, 1-based.
        line: usize,
        /// Column in characters, 1-based.
        column: usize,
        /// The nesting limit.
        limit: usize,
    },
    /// The text has no axiom line.
    #[error("no axiom: expected a line 'ω : …', 'w : …' or 'axiom: …'")]
    MissingAxiom,
}

impl ParseError {
    /// Line and column (1-based, columns in characters) of the fault, if it has one.
    pub fn position(&self) -> Option<(usize, usize)> {
        match self {
            ParseError::Expected { line, column, .. }
            | ParseError::UnknownName { line, column, .. }
            | ParseError::Arity { line, column, .. }
            | ParseError::Invalid { line, column, .. }
            | ParseError::UnterminatedComment { line, column }
            | ParseError::TooDeep { line, column, .. } => Some((*line, *column)),
            ParseError::MissingAxiom => None,
        }
    }
}

/// An error while rewriting.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum DeriveError {
    /// The next string would hold more modules than allowed; nothing was allocated.
    #[error("step {step} would produce {needed} modules, over the limit of {limit} (Limits::max_modules)")]
    TooManyModules {
        /// The derivation step (1-based) that would exceed the limit.
        step: u32,
        /// Modules that step would produce.
        needed: u64,
        /// The limit.
        limit: usize,
    },
    /// The next string would hold more parameters than allowed; nothing was allocated.
    #[error("step {step} would produce {needed} parameters, over the limit of {limit} (Limits::max_params)")]
    TooManyParams {
        /// The derivation step (1-based) that would exceed the limit.
        step: u32,
        /// Parameters that step would produce.
        needed: u64,
        /// The limit.
        limit: usize,
    },
    /// More derivation steps were asked for than allowed.
    #[error("{steps} derivation steps asked for, over the limit of {limit} (Limits::max_steps)")]
    TooManySteps {
        /// Steps asked for.
        steps: u32,
        /// The limit.
        limit: u32,
    },
    /// The derivation wrote more modules over all its steps than allowed.
    #[error("step {step}: more than {limit} modules written over all steps so far (Limits::max_work)")]
    TooMuchWork {
        /// The step after which the budget was spent.
        step: u32,
        /// The limit.
        limit: u64,
    },
    /// An expression produced NaN or an infinity.
    #[error("step {step}: a parameter of module '{symbol}' became {value} (production at line {line})")]
    NonFinite {
        /// The derivation step (1-based; 0 for the axiom).
        step: u32,
        /// The module whose parameter it is.
        symbol: char,
        /// The value, as Rust prints it.
        value: String,
        /// Line of the production (or axiom) that computed it.
        line: usize,
    },
    /// No step count in the text and none given.
    #[error("the system sets no step count ('n = …') and none was given")]
    NoSteps,
}

/// An error while the turtle reads a derived string.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum InterpretError {
    /// `]` with no matching `[`.
    #[error("module {index}: ']' pops an empty turtle stack (unbalanced brackets)")]
    UnbalancedPop {
        /// Index of the module in the string.
        index: usize,
    },
    /// `}` with no open polygon.
    #[error("module {index}: '}}' closes no open polygon (unbalanced braces)")]
    UnbalancedPolygon {
        /// Index of the module in the string.
        index: usize,
    },
    /// A setting that cannot be used (NaN, negative height, …).
    #[error("bad interpretation setting {name}: {value}")]
    BadSetting {
        /// The setting's name.
        name: &'static str,
        /// Its value.
        value: String,
    },
    /// The turtle left the finite numbers (e.g. an enormous step length).
    #[error("module {index}: the turtle position became non-finite")]
    NonFinite {
        /// Index of the module in the string.
        index: usize,
    },
}

/// Any error of the engine, for callers that run all three stages.
#[derive(Clone, Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum LsystemError {
    /// Parsing failed.
    #[error(transparent)]
    Parse(#[from] ParseError),
    /// Derivation failed.
    #[error(transparent)]
    Derive(#[from] DeriveError),
    /// Interpretation failed.
    #[error(transparent)]
    Interpret(#[from] InterpretError),
}
