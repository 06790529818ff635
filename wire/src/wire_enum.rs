//! [`wire_enum!`]: an enum carried on the wire as a `u32`, with its list of values, its decoding
//! and its report name declared once.

/// Declares a `#[repr(u32)]` enum whose values cross process boundaries as `u32`, with
/// `ALL` (every value in declaration order), `from_u32` (decoding; unknown values give `None`)
/// and `name` (the name on the command line and in reports), each variant written as
/// `Variant = value => "name"`.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal => $text:literal, )+
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value, )+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: [$name; [$($value),+].len()] = [$($name::$variant),+];

            /// Decodes the wire value; unknown values give `None`.
            pub fn from_u32(v: u32) -> Option<Self> {
                Self::ALL.into_iter().find(|x| *x as u32 == v)
            }

            /// The name used on the command line and in reports.
            pub fn name(self) -> &'static str {
                match self {
                    $( $name::$variant => $text, )+
                }
            }
        }
    };
}
