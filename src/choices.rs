//! Enums named by words (`smooth`, `wide`, `expert`): `NAMES`, `name()`
//! and `FromStr` from one list, so the command line (`src/cli/`) parses
//! library types without the library depending on clap.

/// Implement `NAMES`, `name()` and `FromStr` for a fieldless enum from
/// `Variant => "word"` pairs.
macro_rules! named_choices {
    ($ty:ident { $($variant:ident => $word:literal),+ $(,)? }) => {
        impl $ty {
            /// Every value's name, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($word),+];

            /// The value's name (command line, output).
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $word),+
                }
            }
        }

        impl std::str::FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($word => Ok($ty::$variant),)+
                    other => Err(format!("unknown {} `{other}`; one of {}", stringify!($ty), Self::NAMES.join(", "))),
                }
            }
        }
    };
}

pub(crate) use named_choices;
