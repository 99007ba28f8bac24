//! L-system engine (see mod docs once written).
