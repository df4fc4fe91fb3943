//! Reference finite-volume mesh solver (work in progress).
