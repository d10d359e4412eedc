//! The vocabulary of the vantage pipeline: every code that crosses the wire as a plain integer
//! (mission phases, navigator states, terminations, viewpoint kinds, stop reasons, pose sources)
//! as an enum, and every set of bits (viewpoint triggers, object flags) as a small flag type.
//!
//! Each enum has its wire representation (`#[repr(u8)]` or `#[repr(u32)]`, the type of the
//! message field that carries it), `code()` and `TryFrom` of that integer, `name()` (the
//! snake_case name the run's report and logs use) and `ALL`. The messages in `vantage-msg` keep
//! raw integer fields; the libraries take and return these types, and nobody keeps a copy of
//! the numbers.
//!
//! With the feature `serde`, every type also derives serde's traits (for recorded streams).
//!
//! Architecture invariant: no dependencies (but serde, behind its feature), no messages, no logic beyond converting codes; the
//! pure-logic libraries (planner, navigator, viewpoints) can use it without the IPC crate.

#![cfg_attr(test, allow(clippy::unwrap_used))]

mod flags;
mod kinds;

pub use flags::{ObjectFlags, UnknownBits, ViewpointTriggers};
pub use kinds::{MissionPhase, NavState, PoseSource, StopReason, Termination, ViewpointKind};

use std::fmt;

/// A code that is not one of its vocabulary's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownCode {
    /// The type the code was meant for, e.g. `"MissionPhase"`.
    pub vocabulary: &'static str,
    pub code: u32,
}

impl fmt::Display for UnknownCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} code {}", self.vocabulary, self.code)
    }
}

impl std::error::Error for UnknownCode {}

/// Defines a fieldless wire enum with its code, name, `ALL`, `TryFrom` of the code, the code
/// from the enum and `Display` (the name).
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident: $repr:ty {
            $($(#[$vmeta:meta])* $variant:ident = $code:literal => $text:literal,)+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[repr($repr)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $code,)+
        }

        impl $name {
            /// Every value, in the order of the codes.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The value on the wire.
            pub const fn code(self) -> $repr {
                self as $repr
            }

            /// The snake_case name, as in the run's report.
            pub const fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }
        }

        impl TryFrom<$repr> for $name {
            type Error = crate::UnknownCode;

            fn try_from(code: $repr) -> Result<$name, crate::UnknownCode> {
                match code {
                    $($code => Ok($name::$variant),)+
                    _ => Err(crate::UnknownCode { vocabulary: stringify!($name), code: u32::from(code) }),
                }
            }
        }

        impl From<$name> for $repr {
            fn from(value: $name) -> $repr {
                value.code()
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

pub(crate) use wire_enum;

#[cfg(test)]
mod tests;
