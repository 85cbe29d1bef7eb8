// Placeholder: owned by the scan_log work package; replaced by its implementation.
