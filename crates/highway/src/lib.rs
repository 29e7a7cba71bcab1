//! highway-env port (see issue 3).
