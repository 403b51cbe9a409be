//! Placeholder, filled in by the next commits of this branch.
