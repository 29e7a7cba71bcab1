//! The Z3 bridge (filled in below).
