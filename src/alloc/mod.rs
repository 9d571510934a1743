//! The allocation rules.
