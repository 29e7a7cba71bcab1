//! Networks (see issue 4).
