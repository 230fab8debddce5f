//! Facility design constraints (placeholder).
