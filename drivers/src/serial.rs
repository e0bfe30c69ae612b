//! Serial ports (filled in by the RPLIDAR work).
