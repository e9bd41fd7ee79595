//! Logging that goes through `defmt` on the board (feature `defmt`) and
//! through `log` on a host. Format strings use only `{}` with integers,
//! floats and `&str`, which both back ends accept.

/// Logs at info level through the selected back end.
macro_rules! board_info {
    ($($arg:tt)*) => {{
        #[cfg(feature = "defmt")]
        { defmt::info!($($arg)*); }
        #[cfg(not(feature = "defmt"))]
        { log::info!($($arg)*); }
    }};
}

/// Logs at warn level through the selected back end.
macro_rules! board_warn {
    ($($arg:tt)*) => {{
        #[cfg(feature = "defmt")]
        { defmt::warn!($($arg)*); }
        #[cfg(not(feature = "defmt"))]
        { log::warn!($($arg)*); }
    }};
}

/// Logs at debug level through the selected back end.
macro_rules! board_debug {
    ($($arg:tt)*) => {{
        #[cfg(feature = "defmt")]
        { defmt::debug!($($arg)*); }
        #[cfg(not(feature = "defmt"))]
        { log::debug!($($arg)*); }
    }};
}

pub(crate) use {board_debug, board_info, board_warn};
