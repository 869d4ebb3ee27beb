//! Receding-horizon driver (placeholder, filled below).
