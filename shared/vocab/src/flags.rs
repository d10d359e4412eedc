//! The wire bit sets.

use std::fmt;

/// Bits that are not flags of their set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownBits {
    /// The type the bits were meant for, e.g. `"ObjectFlags"`.
    pub vocabulary: &'static str,
    /// The bits that are no flag of it.
    pub bits: u32,
}

impl fmt::Display for UnknownBits {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown {} bits {:#x}", self.vocabulary, self.bits)
    }
}

impl std::error::Error for UnknownBits {}

/// Defines a set of flags over an integer: named one-bit constants, `ALL`, `bits()`,
/// `contains`, union, `names()` and `TryFrom` of the bits (rejecting bits that are no flag).
macro_rules! wire_flags {
    (
        $(#[$meta:meta])*
        pub struct $name:ident: $repr:ty {
            $($(#[$vmeta:meta])* const $flag:ident = $bit:literal => $text:literal;)+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        pub struct $name($repr);

        impl $name {
            $($(#[$vmeta])* pub const $flag: $name = $name($bit);)+

            /// No flag.
            pub const EMPTY: $name = $name(0);

            /// Every flag, one bit each, in the order of the bits.
            pub const ALL: &'static [$name] = &[$($name::$flag),+];

            const NAMES: &'static [($name, &'static str)] = &[$(($name::$flag, $text)),+];

            /// The value on the wire.
            pub const fn bits(self) -> $repr {
                self.0
            }

            /// The flags among `bits`, ignoring bits that are no flag (a tolerant reader of the
            /// wire; `TryFrom` rejects them instead).
            pub const fn from_bits_truncate(bits: $repr) -> $name {
                let mut known = 0;
                let mut i = 0;
                while i < $name::ALL.len() {
                    known |= $name::ALL[i].0;
                    i += 1;
                }
                $name(bits & known)
            }

            /// True when every flag of `other` is set here.
            pub const fn contains(self, other: $name) -> bool {
                self.0 & other.0 == other.0
            }

            /// True when some flag of `other` is set here.
            pub const fn intersects(self, other: $name) -> bool {
                self.0 & other.0 != 0
            }

            pub const fn is_empty(self) -> bool {
                self.0 == 0
            }

            /// The flags of both.
            #[must_use]
            pub const fn union(self, other: $name) -> $name {
                $name(self.0 | other.0)
            }

            /// Sets the flags of `other` when `on`.
            pub fn set(&mut self, other: $name, on: bool) {
                if on {
                    self.0 |= other.0;
                } else {
                    self.0 &= !other.0;
                }
            }

            /// The snake_case names of the flags that are set, in the order of the bits.
            pub fn names(self) -> impl Iterator<Item = &'static str> {
                $name::NAMES.iter().filter(move |(flag, _)| self.contains(*flag)).map(|(_, text)| *text)
            }
        }

        impl TryFrom<$repr> for $name {
            type Error = crate::UnknownBits;

            fn try_from(bits: $repr) -> Result<$name, crate::UnknownBits> {
                match bits & !$name::from_bits_truncate(bits).0 {
                    0 => Ok($name(bits)),
                    unknown => Err(crate::UnknownBits { vocabulary: stringify!($name), bits: u32::from(unknown) }),
                }
            }
        }

        impl From<$name> for $repr {
            fn from(value: $name) -> $repr {
                value.0
            }
        }

        impl std::ops::BitOr for $name {
            type Output = $name;

            fn bitor(self, other: $name) -> $name {
                self.union(other)
            }
        }

        impl std::ops::BitOrAssign for $name {
            fn bitor_assign(&mut self, other: $name) {
                self.0 |= other.0;
            }
        }
    };
}

wire_flags! {
    /// Which regeneration rules fired (`ViewpointSets::triggers`).
    pub struct ViewpointTriggers: u32 {
        /// V_e: the grid was updated.
        const GRID_UPDATE = 1 => "grid_update";
        /// V_c: the free area grew by more than th_f since the last generation.
        const FREE_AREA_GROWTH = 2 => "free_area_growth";
        /// V_c: exploration is complete.
        const EXPLORATION_COMPLETE = 4 => "exploration_complete";
        /// V_v: a new low-confidence object was detected.
        const NEW_LOW_CONFIDENCE_OBJECT = 8 => "new_low_confidence_object";
        /// V_c extended: while exploring, the free area grew by more than the generator's
        /// `incremental_growth_m2` since the last V_c generation or extension.
        const NEW_AREA = 16 => "new_area";
    }
}

wire_flags! {
    /// Flags of a fused object (`MapObject::flags`).
    pub struct ObjectFlags: u16 {
        /// The first observation was below the confidence threshold: the object needs
        /// verification.
        const LOW_CONFIDENCE = 1 => "low_confidence";
        /// Some observation reached the confidence threshold.
        const VERIFIED = 2 => "verified";
    }
}
