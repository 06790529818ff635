//! [`config_section!`]: one declaration per configuration key.

/// Declares one `[section]` of the configuration. Each key is written once, as
///
/// ```text
/// /// documentation (what `pcag config` prints above the key)
/// name: Type = default, [lowest, highest];
/// ```
///
/// which gives the struct field (with that documentation), its `Default`, its entry in `KEYS`
/// and, when a range is given, its check in `check_ranges`. A range bound may use the section
/// by the name given after the section's name (for example `[c.policy_rate_hz, 90.0]`). Checks
/// that are not a range (layouts, lists, cross-section rules) stay in `Config::validate`.
macro_rules! config_section {
    (
        $(#[doc = $sdoc:literal])*
        $name:ident $section:literal ($this:ident) {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr $(, [$lo:expr, $hi:expr])? ;
            )+
        }
    ) => {
        $(#[doc = $sdoc])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )+
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $( $field: $default, )+ }
            }
        }

        impl $name {
            /// The section's name in the TOML file.
            pub const SECTION: &'static str = $section;

            /// Every key of the section with its documentation, in declaration order.
            pub const KEYS: &'static [(&'static str, &'static str)] =
                &[ $( (stringify!($field), concat!($($doc),+)), )+ ];

            /// Checks every key that declares a range; the error names the first bad key.
            #[allow(unused_variables)]
            pub fn check_ranges(&self) -> Result<(), $crate::ConfigError> {
                let $this = self;
                $( $(
                    $crate::check_range(
                        concat!($section, ".", stringify!($field)),
                        $this.$field as f64,
                        $lo,
                        $hi,
                    )?;
                )? )+
                Ok(())
            }
        }
    };
}
