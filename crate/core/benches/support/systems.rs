//! The L-systems the throughput measurements derive, shared by `benches/lsystem.rs`
//! (criterion, native) and `crate/bench` (the native-versus-wasm harness).

#![allow(dead_code)]

use treesketch_core::lsystem::Limits;

/// Limits high enough for the big derivations.
pub const BIG: Limits =
    Limits { max_modules: 100_000_000, max_params: 200_000_000, max_steps: 100, max_work: u64::MAX };

/// ABOP Fig. 1.24a, 9 steps: 4.9 M symbols.
pub const FIG_1_24A: &str = "n = 9\nδ = 25.7\nω : F\np1 : F → F[+F]F[-F]F\n";

/// Honda's tree (ABOP §2.2), 19 steps, parametric with expressions.
pub const HONDA: &str = "n = 19
#define r1 0.9
#define r2 0.6
#define a0 45
#define a2 45
#define d 137.5
#define wr 0.707
ω : A(1,10)
p1: A(l,w) : * → !(w)F(l)[&(a0)B(l*r2,w*wr)]/(d)A(l*r1,w*wr)
p2: B(l,w) : * → !(w)F(l)[- (a2)$C(l*r2,w*wr)]C(l*r1,w*wr)
p3: C(l,w) : * → !(w)F(l)[+ (a2)$B(l*r2,w*wr)]B(l*r1,w*wr)
";

/// Conditions, stochastic groups and `sqrt`, 17 steps.
pub const STOCHASTIC: &str = "n = 17
ω : A(0)
A(t) : t < 100 →(0.6) F(1+t*0.1)[+(30)A(t+1)]A(t+2)
A(t) : t < 100 →(0.4) F(sqrt(t+1))[-(30)A(t+1)]/(137.5)A(t+1)
A(t) : t >= 100 → X
";
