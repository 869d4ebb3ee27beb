//! Shared error classification (embedded-hal style: each driver has its own error type and
//! maps it to an [`ErrorKind`]).

/// What went wrong, independent of the driver. Non-exhaustive: match with a `_` arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A device or a data stream did not answer in time (stale state, no reply).
    Timeout,
    /// The bus or transport failed (bus off, interface down, queue full, I/O error).
    Bus,
    /// The device itself reported a fault (over-current, over-temperature, power reset, ...).
    DeviceFault,
    /// A command was non-finite or outside the configured limits.
    OutOfRange,
    /// A cyclic call was made while the driver was not active.
    NotActive,
    /// A lifecycle transition was requested from the wrong state.
    InvalidTransition,
    /// The configuration is invalid.
    Config,
    /// Anything else.
    Other,
}

impl core::fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::Bus => "bus error",
            ErrorKind::DeviceFault => "device fault",
            ErrorKind::OutOfRange => "out of range",
            ErrorKind::NotActive => "not active",
            ErrorKind::InvalidTransition => "invalid lifecycle transition",
            ErrorKind::Config => "configuration error",
            ErrorKind::Other => "other error",
        };
        f.write_str(s)
    }
}

/// A driver error: anything that can say which [`ErrorKind`] it is.
pub trait Error: core::fmt::Debug + core::fmt::Display {
    /// The shared classification of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

impl Error for core::convert::Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}
