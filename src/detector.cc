// Placeholder: owned by the detector work package; replaced by its implementation.
