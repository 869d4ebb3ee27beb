//! Hardware abstraction for RGF (see the HAL issue).
