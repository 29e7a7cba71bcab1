//! Network verification (see issue 4).
