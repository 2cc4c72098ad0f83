//! The macro that turns a registry list into a scene enum.
//!
//! `registry_enum!` takes one line per entry, `Name(ParamsType)` for an entry with
//! parameters or `Name = UnitType` for one without, and generates:
//! - the scene enum (serde, so RON reads `CellList(skin: 0.3)` and `SpineContacts` as before:
//!   a newtype variant around a params struct parses and prints as the struct's fields
//!   under ron's `unwrap_variant_newtypes` extension, which [`crate::scene`] turns on);
//! - `params()`, the entry's parameters as the object-safe trait (name, role, checks);
//! - `visit()` / `visit_mut()`, which hand the concrete params type to a generic visitor (how
//!   generic code, such as building a system for a dimension, reaches each entry);
//! - `ENTRIES`, every entry's [`Info`](super::Info), in the order listed.

/// Generates a scene enum and its dispatch from a registry list (see the module docs).
macro_rules! registry_enum {
    (
        $(#[$meta:meta])*
        pub enum $Enum:ident: $Dyn:ident, $Params:ident, $Visit:ident, $VisitMut:ident {
            $($body:tt)*
        }
    ) => {
        $crate::registry::table::registry_enum!(@munch [$(#[$meta])*] $Enum $Dyn $Params $Visit $VisitMut [] $($body)*);
    };
    // An entry with parameters: a newtype variant.
    (@munch $m:tt $Enum:ident $Dyn:ident $Params:ident $Visit:ident $VisitMut:ident [$($acc:tt)*]
        $(#[doc = $doc:literal])* $Name:ident($P:ty), $($rest:tt)*) => {
        $crate::registry::table::registry_enum!(@munch $m $Enum $Dyn $Params $Visit $VisitMut
            [$($acc)* {[$(#[doc = $doc])*] $Name ($P) ; [$Enum::$Name(p)] ; (*p) ; $P}]
            $($rest)*);
    };
    // An entry without parameters: a unit variant.
    (@munch $m:tt $Enum:ident $Dyn:ident $Params:ident $Visit:ident $VisitMut:ident [$($acc:tt)*]
        $(#[doc = $doc:literal])* $Name:ident = $P:path, $($rest:tt)*) => {
        $crate::registry::table::registry_enum!(@munch $m $Enum $Dyn $Params $Visit $VisitMut
            [$($acc)* {[$(#[doc = $doc])*] $Name () ; [$Enum::$Name] ; ($P) ; $P}]
            $($rest)*);
    };
    (@munch [$($meta:tt)*] $Enum:ident $Dyn:ident $Params:ident $Visit:ident $VisitMut:ident
        [$({[$($doc:tt)*] $Name:ident ($($P0:ty)?) ; [$($pat:tt)*] ; $expr:tt ; $P:ty})*]) => {
        $($meta)*
        pub enum $Enum {
            $($($doc)* $Name $(($P0))?,)*
        }

        impl $Enum {
            /// Every entry's description, in registry order.
            pub const ENTRIES: &'static [&'static $crate::registry::Info] =
                &[$(&<$P as $Params>::INFO),*];

            /// The entry's parameters.
            pub fn params(&self) -> &dyn $Dyn {
                match self {
                    $($($pat)* => &$expr,)*
                }
            }

            /// Hands the entry's concrete parameters to `v`.
            pub fn visit<V: $Visit>(&self, v: V) -> V::Output {
                match self {
                    $($($pat)* => v.visit(&$expr),)*
                }
            }

            /// Hands the entry's concrete parameters to `v`, mutably (resolution fills in
            /// derived values).
            #[allow(unused_variables)]
            pub fn visit_mut<V: $VisitMut>(&mut self, v: V) -> V::Output {
                match self {
                    $($($pat)* => v.visit(&mut $expr),)*
                }
            }
        }
    };
}

pub(crate) use registry_enum;
