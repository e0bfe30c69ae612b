//! ROSArduinoBridge (filled in by the motor work).
