//! RPLIDAR (filled in by the RPLIDAR work).
